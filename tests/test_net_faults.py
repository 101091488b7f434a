"""Fault decisions: loss rates for a seed, loss by round, delay and jitter, partitions, range."""

from __future__ import annotations

import math
import random

import pytest

from companion.net import FaultConfig, FaultModel, Partition

N = 20_000


def drop_rate(model: FaultModel, round_: int | None = None, sender: int = 1, receiver: int = 2) -> float:
    drops = sum(model.decide(sender, receiver, round_, 0.0).dropped for _ in range(N))
    return drops / N


def tolerance(p: float) -> float:
    """Five binomial standard deviations: a correct model fails this about once in 3 million runs."""
    return 5.0 * math.sqrt(p * (1.0 - p) / N)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("loss", [0.05, 0.2, 0.5])
def test_loss_rate_is_within_tolerance_for_a_seed(seed: int, loss: float) -> None:
    rate = drop_rate(FaultModel(FaultConfig(loss=loss), random.Random(seed)))
    assert abs(rate - loss) < tolerance(loss), rate


def test_a_seed_fixes_every_decision() -> None:
    config = FaultConfig(loss=0.3, jitter_s=0.2)

    def run(seed: int) -> list[float | None]:
        model = FaultModel(config, random.Random(seed))
        return [model.decide(1, 2, None, 0.0).deliver_at_s for _ in range(200)]

    assert run(7) == run(7)
    assert run(7) != run(8)


def test_loss_by_round_is_the_papers_18_then_9_percent() -> None:
    model = FaultModel(FaultConfig(loss=0.0, loss_by_round=(0.18, 0.09)), random.Random(3))
    assert abs(drop_rate(model, round_=0) - 0.18) < tolerance(0.18)
    assert abs(drop_rate(model, round_=1) - 0.09) < tolerance(0.09)
    assert drop_rate(model, round_=2) == 0.0  # later rounds fall back to `loss`
    assert drop_rate(model, round_=None) == 0.0  # messages without a round too
    assert model.loss_probability(1, 2, 5) == 0.0


def test_per_link_loss_combines_with_round_loss_as_independent_losses() -> None:
    config = FaultConfig(loss=0.2, link_loss={(1, 2): 0.5})
    model = FaultModel(config, random.Random(5))
    assert model.loss_probability(1, 2, None) == pytest.approx(0.6)
    assert model.loss_probability(2, 1, None) == pytest.approx(0.2)  # directed
    assert abs(drop_rate(model) - 0.6) < tolerance(0.6)
    assert abs(drop_rate(model, sender=2, receiver=1) - 0.2) < tolerance(0.2)


def test_delay_and_jitter_bound_and_spread_delivery_times() -> None:
    model = FaultModel(FaultConfig(delay_s=0.05, jitter_s=0.02), random.Random(1))
    times = [model.decide(1, 2, 0, 10.0).deliver_at_s for _ in range(N)]
    assert all(t is not None and 10.05 <= t <= 10.07 for t in times)
    mean = sum(t for t in times if t is not None) / N
    assert abs(mean - 10.06) < 5 * 0.02 / math.sqrt(12 * N)
    assert FaultModel().decide(1, 2, 0, 3.0).deliver_at_s == 3.0  # a perfect network is instant


def test_a_partition_cuts_only_across_its_boundary_and_heals() -> None:
    cut = Partition(frozenset({1, 2}), start_s=10.0, end_s=20.0)
    model = FaultModel(FaultConfig(partitions=(cut,)))
    for now_s in (0.0, 9.99, 20.0, 30.0):
        assert not model.decide(1, 3, None, now_s).dropped
    for now_s in (10.0, 15.0, 19.99):
        assert model.decide(1, 3, None, now_s).reason == "partition"
        assert model.decide(3, 2, None, now_s).reason == "partition"
        assert not model.decide(1, 2, None, now_s).dropped  # inside the cut-off set
        assert not model.decide(3, 4, None, now_s).dropped  # among the rest


def test_range_limited_links_follow_positions() -> None:
    model = FaultModel(FaultConfig(range_m=1000.0))
    positions = {1: (0.0, 0.0), 2: (600.0, 800.0), 3: (600.0, 800.1)}
    assert not model.decide(1, 2, None, 0.0, positions).dropped  # exactly 1000 m
    assert model.decide(1, 3, None, 0.0, positions).reason == "range"
    assert not model.decide(1, 255, None, 0.0, positions).dropped  # no position: not limited
    assert not FaultModel().decide(1, 3, None, 0.0, positions).dropped  # full topology


def test_scenario_network_block_parses() -> None:
    config = FaultConfig.from_dict(
        {
            "topology": "range",
            "range_m": 2500,
            "loss": 0.01,
            "delay_ms": 20,
            "jitter_ms": 5,
            "loss_by_round": [0.18, 0.09],
            "links": [{"between": [1, 2], "loss": 0.5}],
            "partitions": [{"ids": [3, 4], "start_s": 100, "end_s": 160}],
        }
    )
    assert config.range_m == 2500.0 and config.loss == 0.01
    assert (config.delay_s, config.jitter_s) == (0.02, 0.005)
    assert config.loss_by_round == (0.18, 0.09)
    assert config.link_loss == {(1, 2): 0.5, (2, 1): 0.5}
    assert config.partitions == (Partition(frozenset({3, 4}), 100.0, 160.0),)


def test_a_faults_command_overrides_only_the_keys_it_gives() -> None:
    base = FaultConfig.from_dict({"loss": 0.1, "delay_ms": 30})
    changed = FaultConfig.from_dict({"partitions": [{"ids": [5]}]}, base=base)
    assert (changed.loss, changed.delay_s) == (0.1, 0.03)
    assert changed.partitions == (Partition(frozenset({5}), 0.0, math.inf),)
    assert FaultConfig.from_dict({"topology": "full"}, base=FaultConfig(range_m=5.0)).range_m is None
    assert FaultConfig.from_dict({"topology": "full", "range_m": 5.0}).range_m is None
    assert FaultConfig.from_dict({"range_m": 5.0}).range_m == 5.0
    assert FaultConfig.from_dict({"range_m": None}, base=FaultConfig(range_m=5.0)).range_m is None
    assert FaultConfig.from_dict({"delay_ms": None, "loss_by_round": None}, base=base) == base
    assert FaultConfig.from_dict({"dead_reckoning": True}, base=base) == base  # an agent setting


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ({"los": 0.1}, "unknown network fault keys"),
        ({"loss": 1.5}, r"outside \[0, 1\]"),
        ({"loss_by_round": [0.1, -0.2]}, r"outside \[0, 1\]"),
        ({"delay_ms": -1}, ">= 0"),
        ({"topology": "mesh"}, "not 'full' or 'range'"),
        ({"topology": "range"}, "needs range_m"),
        ({"links": [{"loss": 0.3}]}, "bad network fault spec"),
        ({"partitions": [{"start_s": 1}]}, "bad network fault spec"),
        ({"loss": "lots"}, "could not convert"),
    ],
)
def test_bad_fault_specs_are_clear_errors(spec: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        FaultConfig.from_dict(spec)


def test_a_live_faults_command_counts_partition_windows_from_its_sending() -> None:
    model = FaultModel(rng=random.Random(0))
    body = {"loss": 0.25, "partitions": [{"ids": [3], "start_s": 10, "end_s": 20}]}
    assert model.apply_command(body, sent_s=1000.0) is None
    assert model.config.loss == 0.25
    assert model.config.partitions == (Partition(frozenset({3}), 1010.0, 1020.0),)
    assert model.decide(3, 1, None, 1015.0).reason == "partition"
    assert not model.perfect
    assert model.apply_command({"partitions": [{"ids": [2]}]}, sent_s=50.0) is None  # open-ended
    assert model.config.partitions == (Partition(frozenset({2}), 50.0, math.inf),)
    assert model.config.loss == 0.25  # keys not given stay


def test_a_bad_live_faults_command_changes_nothing_and_says_why() -> None:
    model = FaultModel(FaultConfig(loss=0.1))
    error = model.apply_command({"loss": 3.0}, sent_s=0.0)
    assert error is not None and "outside [0, 1]" in error
    assert model.apply_command({"jitter": 1}, sent_s=0.0) is not None  # unknown key
    assert model.apply_command({"partitions": [7]}, sent_s=0.0) is not None  # not a partition
    assert model.apply_command({"partitions": [{"ids": [1], "end_s": None}]}, sent_s=0.0) is not None
    assert model.config == FaultConfig(loss=0.1)
    assert model.apply_command({"loss": 0.0}, sent_s=0.0) is None and model.perfect
