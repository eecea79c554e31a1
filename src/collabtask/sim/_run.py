"""``run``: one scenario, one seed, to its report -- with attackers when it has any."""

from __future__ import annotations

from collections.abc import Mapping

from collabtask.execution import ExecutorFactory
from collabtask.tasks import TaskLibrary

from ._engine import NodeFactory, Simulation, Tap
from ._hostile import HostileSimulation
from ._report import Report
from ._scenario import Scenario

__all__ = ["run", "simulation"]


def run(
    scenario: Scenario,
    seed: int | None = None,
    *,
    node_factory: NodeFactory | None = None,
    executors: Mapping[str, ExecutorFactory] | None = None,
    library: TaskLibrary | None = None,
    log_events: bool = True,
    tap: Tap | None = None,
) -> Report:
    """Run ``scenario`` with ``seed`` (default: the scenario's) and return its :class:`Report`.

    Deterministic: the same scenario and seed give the same report (except
    ``wall_time``).
    """
    return simulation(
        scenario,
        seed,
        node_factory=node_factory,
        executors=executors,
        library=library,
        log_events=log_events,
        tap=tap,
    ).run()


def simulation(
    scenario: Scenario,
    seed: int | None = None,
    *,
    node_factory: NodeFactory | None = None,
    executors: Mapping[str, ExecutorFactory] | None = None,
    library: TaskLibrary | None = None,
    log_events: bool = True,
    tap: Tap | None = None,
) -> Simulation:
    """The simulation :func:`run` runs (to inspect its nodes after :meth:`Simulation.run`)."""
    if scenario.hostiles or scenario.security.auth:  # issue 8: attackers, authentication
        return HostileSimulation(
            scenario,
            seed,
            node_factory=node_factory,
            executors=executors,
            library=library,
            log_events=log_events,
        )
    return Simulation(
        scenario,
        seed,
        node_factory=node_factory,
        executors=executors,
        library=library,
        log_events=log_events,
        tap=tap,
    )
