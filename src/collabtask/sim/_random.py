"""Random fault scenarios for deterministic simulation testing (the paper's Claims 1 and 2).

:func:`random_fault_scenario` draws a whole scenario from a seed: a team at
random positions around a target, one operator injecting tasks, i.i.d. loss
up to ``max_loss``, random delay and jitter, vehicles lost (and optionally
restarted) and an optional partition — while keeping the conditions under
which the paper's claims promise something:

* **Claim 1** (completion): at least ``survivors`` vehicles (default: the
  size of the template, so a three-phase task still has three distinct
  vehicles) run from the start to the end; losses are spaced at least
  ``t_sync`` apart, so a vehicle is never lost before another has had
  ``t_sync`` to learn the pending tasks from status reports or challenges.
* **Claim 2** (duplication): ``partition="heals"`` splits the team in two
  for a while and heals it ``heal_by`` seconds after the last injection (the
  duplicate assignees must then be resolved to one);
  ``partition="lasts"`` keeps it through the end (a duplicate is then
  expected and must be *reported*, not hidden).

The coupling campaign (``collabtask soak``, issue 11) asks for faults that
*can* break a tight coupling yet leave the protocol a way to keep it:
``ring`` puts every vehicle about as far from the targets as every other (a
spare can stand in for a lost assignee), ``lose_after`` loses the first
vehicle a few seconds after the injection (while its award is pending), and
``heal_after`` heals the partition long before the crossings.

The same seed always gives the same scenario; it also becomes the scenario's
default run seed.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping
from typing import Literal

from collabtask.execution import Vehicle
from collabtask.tasks import TaskLibrary

from ._scenario import Fault, Injection, Network, Operator, Partition, Scenario

__all__ = ["random_fault_scenario"]

PartitionMode = Literal["none", "heals", "lasts"]


def random_fault_scenario(
    seed: int,
    *,
    vehicles: int = 5,
    template: str = "verify",
    tasks: int = 1,
    max_loss: float = 0.3,
    max_delay: float = 0.2,
    max_jitter: float = 0.1,
    lost: int | None = None,
    restart: bool = False,
    survivors: int | None = None,
    partition: PartitionMode = "none",
    heal_by: float = 10.0,
    t_sync: float = 45.0,
    radius: float = 2000.0,
    kind: str = "fixed-wing",
    duration: float = 400.0,
    config: Mapping[str, float | int | bool | str] | None = None,
    ring: tuple[float, float] | None = None,
    lose_after: tuple[float, float] | None = None,
    heal_after: tuple[float, float] | None = None,
) -> Scenario:
    """A random scenario for ``seed`` that keeps the paper's claim conditions.

    ``survivors`` defaults to the number of executable tasks ``template``
    decomposes into in the default task library (1 for a bare task kind, 3
    for ``"three-phase"``).  ``lost`` defaults to a random number of
    the other vehicles.  Losses happen after the first injection, spaced
    ``t_sync`` + U(0, ``t_sync``) apart, and all before ``duration``; with
    ``restart`` each lost vehicle comes back (a fresh node) ``t_sync`` later.

    ``ring=(lo, hi)`` places every vehicle U(lo, hi) metres from the origin
    (default: anywhere in the disc of ``radius``, uniformly by area);
    ``lose_after=(lo, hi)`` loses the first vehicle U(lo, hi) s after the first
    injection (default U(0, ``t_sync``)); ``heal_after=(lo, hi)`` heals the
    partition U(lo, hi) s after it starts (default ``heal_by`` after the last
    injection).
    """
    if vehicles < 1:
        raise ValueError(f"vehicles must be >= 1, got {vehicles}")
    if not 0 <= max_loss <= 1:
        raise ValueError(f"max_loss must be in [0, 1], got {max_loss}")
    keep = _template_size(template) if survivors is None else survivors
    if survivors is None and keep > vehicles:
        raise ValueError(
            f"template {template!r} needs {keep} distinct vehicles alive to be flown, "
            f"so the team needs at least {keep}; got {vehicles}"
        )
    if not 1 <= keep <= vehicles:
        raise ValueError(f"survivors must be in [1, vehicles={vehicles}], got {keep}")
    rng = random.Random(f"random_fault_scenario:{seed}")

    team: list[Vehicle] = []
    for i in range(vehicles):
        r = rng.uniform(*ring) if ring else radius * math.sqrt(rng.uniform(0.05, 1.0))
        a = rng.uniform(0.0, 2 * math.pi)
        team.append(
            Vehicle(
                id=f"v{i + 1}",
                kind=kind,
                at=(
                    round(r * math.cos(a), 1),
                    round(r * math.sin(a), 1),
                    float(rng.randrange(360)),
                ),
            )
        )
    operator = Operator(id="op1")

    injections = tuple(
        Injection(
            name=f"task{k + 1}",
            time=round(rng.uniform(1.0, 20.0), 3),
            operator=operator.id,
            template=template,
            at=(round(rng.uniform(-200.0, 200.0), 1), round(rng.uniform(-200.0, 200.0), 1)),
        )
        for k in range(tasks)
    )
    first = min(i.time for i in injections) if injections else 0.0
    last = max(i.time for i in injections) if injections else 0.0

    # Claim 1: survivors run throughout; the others may be lost, one at a time.
    ids = [v.id for v in team]
    rng.shuffle(ids)
    mortal = ids[keep:]
    n_lost = rng.randint(0, len(mortal)) if lost is None else min(lost, len(mortal))
    faults: list[Fault] = []
    t = first + (rng.uniform(*lose_after) if lose_after else rng.uniform(0.0, t_sync))
    for victim in mortal[:n_lost]:
        if t >= duration:
            break
        faults.append(Fault(type="lost", vehicle=victim, time=round(t, 3)))
        if restart and t + t_sync < duration:
            faults.append(Fault(type="restart", vehicle=victim, time=round(t + t_sync, 3)))
        t += t_sync + rng.uniform(0.0, t_sync)

    partitions: tuple[Partition, ...] = ()
    if partition != "none" and vehicles >= 2:
        members = [v.id for v in team]
        rng.shuffle(members)
        cut = rng.randint(1, len(members) - 1)
        side_a = (*members[:cut], operator.id)
        side_b = tuple(members[cut:])
        start = round(first + rng.uniform(0.0, 2.0), 3)
        if partition == "lasts":
            end = math.inf
        elif heal_after:
            end = round(start + rng.uniform(*heal_after), 3)
        else:
            end = round(last + heal_by, 3)
        end = min(end, duration)
        if end > start:
            partitions = (Partition(start=start, end=end, groups=(side_a, side_b)),)

    return Scenario(
        name=f"random-{seed}",
        description=(
            f"random fault scenario: {vehicles} vehicles, {tasks} x {template}, "
            f"{n_lost} lost, partition {partition}"
        ),
        duration=duration,
        seed=seed,
        network=Network(
            loss=round(rng.uniform(0.0, max_loss), 4),
            delay=round(rng.uniform(0.001, max_delay), 4),
            jitter=round(rng.uniform(0.0, max_jitter), 4),
            partitions=partitions,
        ),
        config=dict(config or {}),
        vehicles=tuple(team),
        operators=(operator,),
        faults=tuple(sorted(faults, key=lambda f: f.time)),
        injections=injections,
    )


def _template_size(template: str) -> int:
    library = TaskLibrary.default()
    if template in library.templates:
        return len(library.template(template).roles)
    return 1
