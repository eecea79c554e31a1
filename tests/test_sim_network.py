"""The network model: loss rate, delay and jitter bounds, partition intervals."""

from __future__ import annotations

import math
import random

from collabtask.sim import Network, NetworkModel, Partition


def test_loss_rate_matches_the_configured_probability() -> None:
    n = 20_000
    for loss in (0.0, 0.1, 0.3, 0.75):
        model = NetworkModel(Network(loss=loss), random.Random(7))
        dropped = sum(model.transit("a", "b", 0.0) == "loss" for _ in range(n))
        # Binomial: 5 standard deviations either side (never flaky at this n).
        sigma = math.sqrt(n * loss * (1 - loss))
        assert abs(dropped - n * loss) <= 5 * sigma + 1e-9, (loss, dropped)


def test_total_loss_drops_everything() -> None:
    model = NetworkModel(Network(loss=1.0), random.Random(1))
    assert all(model.transit("a", "b", 1.0) == "loss" for _ in range(1000))


def test_delay_with_jitter_stays_within_bounds_and_spreads() -> None:
    model = NetworkModel(Network(delay=0.05, jitter=0.02), random.Random(3))
    delays = [model.transit("a", "b", 0.0) for _ in range(5000)]
    assert all(isinstance(d, float) and 0.05 <= d <= 0.07 for d in delays)
    floats = [d for d in delays if isinstance(d, float)]
    # Uniform jitter: both ends of the interval are visited.
    assert min(floats) < 0.052 and max(floats) > 0.068


def test_no_jitter_means_a_constant_delay() -> None:
    model = NetworkModel(Network(delay=0.2), random.Random(3))
    assert {model.transit("a", "b", t) for t in (0.0, 1.0, 99.0)} == {0.2}


def test_partition_blocks_across_groups_exactly_within_its_interval() -> None:
    net = Network(partitions=(Partition(start=10.0, end=20.0, groups=(("a", "b"), ("c",))),))
    model = NetworkModel(net, random.Random(0))
    for t in (0.0, 9.999, 20.0, 25.0):
        assert isinstance(model.transit("a", "c", t), float), t
    for t in (10.0, 15.0, 19.999):
        assert model.transit("a", "c", t) == "partition", t
        assert model.transit("c", "b", t) == "partition", t
        assert isinstance(model.transit("a", "b", t), float), t


def test_nodes_named_in_no_group_share_one_implicit_group() -> None:
    net = Network(partitions=(Partition(start=0.0, end=5.0, groups=(("a",),)),))
    model = NetworkModel(net, random.Random(0))
    assert isinstance(model.transit("x", "y", 1.0), float)
    assert model.transit("a", "x", 1.0) == "partition"


def test_overlapping_partitions_each_block() -> None:
    net = Network(
        partitions=(
            Partition(start=0.0, end=10.0, groups=(("a",), ("b", "c"))),
            Partition(start=5.0, end=15.0, groups=(("a", "b"), ("c",))),
        )
    )
    model = NetworkModel(net, random.Random(0))
    assert model.transit("b", "c", 7.0) == "partition"
    assert model.transit("a", "b", 7.0) == "partition"
    assert isinstance(model.transit("a", "b", 12.0), float)
    assert list(model.partition_edges()) == [0.0, 10.0, 5.0, 15.0]
