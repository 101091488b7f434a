"""The bus fault schema (`commands.Network`, and `Faults`, the live "faults" command): what a
scenario's network block and a faults command build, what they reject and where, and how
`FaultModel.apply_command` applies a command."""

from __future__ import annotations

import math
import random
from dataclasses import replace
from typing import Any

import pytest
from pydantic import ValidationError

from companion.net.commands import Faults, Network
from companion.net.faults import Bursts, FaultConfig, FaultModel, Partition

BASE = FaultConfig(
    loss=0.1,
    loss_by_round=(0.3,),
    link_loss={(1, 3): 0.5},
    delay_s=0.03,
    jitter_s=0.2,
    range_m=900.0,
    duplicate=0.2,
    bursts=Bursts(3.0, 0.2, 0.8),
)


def test_scenario_network_block_parses() -> None:
    network = Network.model_validate(
        {
            "topology": "range",
            "range_m": 2500,
            "loss": 0.01,
            "delay_ms": 20,
            "jitter_ms": 5,
            "loss_by_round": [0.18, 0.09],
            "links": [{"from": 2, "to": 1, "loss": 0.9}, {"between": [1, 3], "loss": 0.5}],
            "partitions": [{"ids": [3, 4], "start_s": 100, "end_s": 160}],
            "bursts": {"mean_burst_frames": 4, "bad_share": 0.1},
            "duplicate": 0.02,
        }
    )
    config = network.fault_config()
    assert config.range_m == 2500.0 and config.loss == 0.01
    assert (config.delay_s, config.jitter_s) == (0.02, 0.005)
    assert config.loss_by_round == (0.18, 0.09)
    assert config.link_loss == {(2, 1): 0.9, (1, 3): 0.5, (3, 1): 0.5}  # `between`: both directions
    assert config.partitions == (Partition(frozenset({3, 4}), 100.0, 160.0),)
    assert config.bursts == Bursts(4.0, 0.1, bad_loss=1.0) and config.duplicate == 0.02
    assert network.fault_config(since_s=50.0).partitions == (Partition(frozenset({3, 4}), 150.0, 210.0),)
    assert Faults.model_validate({"bursts": None}).fault_config(config).bursts is None  # null: bursts off
    assert Network.model_validate(
        {"bursts": {"mean_burst_frames": 2, "bad_share": 0.5, "bad_loss": 0.4}}
    ).fault_config().bursts == (Bursts(2.0, 0.5, 0.4))
    assert Network().fault_config() == FaultConfig()  # the default network is perfect


def test_each_direction_of_a_pair_gets_its_own_loss_from_two_directed_links() -> None:
    # a directed entry no longer overrides a `between` of the same pair (that is an error now,
    # see the table below): give the two directions as two directed entries
    network = Network.model_validate(
        {"links": [{"from": 1, "to": 2, "loss": 0.0}, {"from": 2, "to": 1, "loss": 0.4}]}
    )
    assert network.fault_config().link_loss == {(1, 2): 0.0, (2, 1): 0.4}


def test_a_faults_command_overrides_only_the_fields_it_gives() -> None:
    base = Network.model_validate({"loss": 0.1, "delay_ms": 30}).fault_config()
    changed = Faults.model_validate({"partitions": [{"ids": [5]}]}).fault_config(base)
    assert (changed.loss, changed.delay_s) == (0.1, 0.03)
    assert changed.partitions == (Partition(frozenset({5}), 0.0, math.inf),)
    cut = Faults.model_validate({"partitions": [{"ids": [5]}], "loss": 0.0}).fault_config(BASE)
    assert cut == replace(BASE, loss=0.0, partitions=(Partition(frozenset({5})),))  # the rest as it was
    assert Faults.model_validate({}).fault_config(BASE) == BASE  # nothing given, nothing changes
    assert Faults.model_validate({"dead_reckoning": True}).fault_config(BASE) == BASE  # an agent setting
    assert Faults.model_validate({"links": []}).fault_config(BASE).link_loss == {}  # replaces the table


def test_the_range_limit_follows_topology_and_range_m() -> None:
    ranged = FaultConfig(range_m=5.0)
    assert Faults.model_validate({"topology": "full"}).fault_config(ranged).range_m is None
    assert Network.model_validate({"topology": "full", "range_m": 5.0}).fault_config().range_m is None
    # a scenario's topology is "full" unless it says "range", so range_m alone limits nothing
    # (as `swarm plan` plans it); the old parser took a bare range_m as a range limit
    assert Network.model_validate({"range_m": 5.0}).fault_config().range_m is None
    assert Network.model_validate({"topology": "random", "range_m": 5.0}).fault_config().range_m is None
    assert Network.model_validate({"topology": "range", "range_m": 5.0}).fault_config().range_m == 5.0
    # a faults command changes only what it gives: a range_m alone sets the current range
    assert Faults.model_validate({"range_m": 7.0}).fault_config(FaultConfig()).range_m == 7.0
    assert Faults.model_validate({"topology": "range", "range_m": 7.0}).fault_config(ranged).range_m == 7.0
    assert Faults.model_validate({"loss": 0.2}).fault_config(ranged).range_m == 5.0


def test_a_faults_command_with_range_m_null_lifts_the_range_limit() -> None:
    assert Faults.model_validate({"range_m": None}).fault_config(FaultConfig(range_m=5.0)).range_m is None


LINK_TWICE = "a link direction is given twice in links"


@pytest.mark.parametrize("model", [Network, Faults])
@pytest.mark.parametrize(
    ("spec", "loc", "fragment"),
    [
        ({"los": 0.1}, "los", "Extra inputs are not permitted"),
        ({"loss": 1.5}, "loss", "less than or equal to 1"),
        ({"loss_by_round": [0.1, -0.2]}, "loss_by_round.1", "greater than or equal to 0"),
        ({"delay_ms": -1}, "delay_ms", "greater than or equal to 0"),
        ({"topology": "mesh"}, "topology", "'full', 'range' or 'random'"),
        ({"topology": "range"}, "", "topology 'range' needs range_m"),
        ({"jitter_ms": math.inf}, "jitter_ms", "finite number"),
        ({"delay_ms": math.nan}, "delay_ms", "finite number"),
        ({"partitions": [{"ids": [1], "end_s": math.nan}]}, "partitions.0.end_s", "finite number"),
        ({"links": [{"loss": 0.3}]}, "links.0", "give between: [a, b], or from: a and to: b"),
        ({"links": [{"from": 1, "loss": 0.3}]}, "links.0", "give between"),
        ({"links": [{"between": [1, 2]}]}, "links.0.loss", "Field required"),
        ({"links": [{"between": [1, 2], "loss": 1.1}]}, "links.0.loss", "less than or equal to 1"),
        ({"links": [{"between": [1, 2, 3], "loss": 0.1}]}, "links.0.between", "at most 2 items"),
        ({"links": [{"between": [1, 2], "from": 1, "to": 2, "loss": 0.1}]}, "links.0", "give between"),
        ({"links": [{"from": 1, "to": 1, "loss": 0.1}]}, "links.0", "two different ids, got 1 twice"),
        ({"links": [{"from": 1, "to": 300, "loss": 0.1}]}, "links.0.to", "less than or equal to 255"),
        ({"links": [{"from": 1, "to": 2, "loss": 0.1}, {"from": 1, "to": 2, "loss": 0.2}]}, "", LINK_TWICE),
        ({"links": [{"between": [1, 2], "loss": 0.4}, {"from": 1, "to": 2, "loss": 0}]}, "", LINK_TWICE),
        ({"links": [{"between": [1, 2], "loss": 0.4}, {"between": [2, 1], "loss": 0.4}]}, "", LINK_TWICE),
        ({"links": [{"between": [1, 2], "loss": 0.1, "lose": 0.1}]}, "links.0.lose", "Extra inputs"),
        ({"links": [7]}, "links.0", "valid dictionary"),
        ({"links": {"between": [1, 2]}}, "links", "valid list"),
        ({"loss_by_round": 0.2}, "loss_by_round", "valid list"),
        ({"delay_ms": None}, "delay_ms", "valid number"),  # null used to mean "not given"
        ({"range_m": 0}, "range_m", "greater than 0"),
        ({"partitions": [{"ids": [math.inf]}]}, "partitions.0.ids.0", "finite number"),
        ({"partitions": [{"start_s": 1}]}, "partitions.0.ids", "Field required"),
        ({"partitions": [{"ids": 3}]}, "partitions.0.ids", "valid list"),
        ({"partitions": [{"ids": []}]}, "partitions.0.ids", "at least 1 item"),
        ({"partitions": [{"ids": [1], "start_s": 5, "end_s": 5}]}, "partitions.0", "end_s 5 must be after"),
        ({"partitions": [{"ids": [1], "start_s": 5, "end_s": 3}]}, "partitions.0", "after start_s 5"),
        ({"partitions": [{"ids": [1], "start_s": -1}]}, "partitions.0.start_s", "greater than or equal to 0"),
        ({"loss": "lots"}, "loss", "valid number"),
        ({"duplicate": 1.5}, "duplicate", "less than or equal to 1"),
        ({"duplicate": "often"}, "duplicate", "valid number"),
        ({"bursts": 3}, "bursts", "valid dictionary"),
        ({"bursts": {}}, "bursts.mean_burst_frames", "Field required"),  # off is `bursts: null` now
        ({"bursts": {"bad_share": 0.1}}, "bursts.mean_burst_frames", "Field required"),
        ({"bursts": {"mean_burst_frames": 2, "bad_share": 0.1, "x": 1}}, "bursts.x", "Extra inputs"),
        (
            {"bursts": {"mean_burst_frames": 0.5, "bad_share": 0.1}},
            "bursts.mean_burst_frames",
            "greater than or equal to 1",
        ),
        (
            {"bursts": {"mean_burst_frames": math.inf, "bad_share": 0.1}},
            "bursts.mean_burst_frames",
            "finite number",
        ),
        (
            {"bursts": {"mean_burst_frames": 2, "bad_share": -0.1}},
            "bursts.bad_share",
            "greater than or equal to 0",
        ),
        ({"bursts": {"mean_burst_frames": 2, "bad_share": 0.7}}, "bursts", "bursts.bad_share 0.7 too large"),
        (
            {"bursts": {"mean_burst_frames": 2, "bad_share": 0.5, "bad_loss": 2}},
            "bursts.bad_loss",
            "less than or equal to 1",
        ),
    ],
)
def test_bad_fault_specs_are_clear_errors(
    model: type[Network], spec: dict[str, Any], loc: str, fragment: str
) -> None:
    with pytest.raises(ValidationError) as caught:
        model.model_validate(spec)
    first = caught.value.errors()[0]
    assert ".".join(str(part) for part in first["loc"]) == loc
    assert fragment in first["msg"], first["msg"]


def test_a_live_faults_command_counts_partition_windows_from_its_sending() -> None:
    model = FaultModel(rng=random.Random(0))
    body = {"loss": 0.25, "partitions": [{"ids": [3], "start_s": 10, "end_s": 20}]}
    assert model.apply_command(Faults.model_validate(body), sent_s=1000.0) is None
    assert model.config.loss == 0.25
    assert model.config.partitions == (Partition(frozenset({3}), 1010.0, 1020.0),)
    assert model.decide(3, 1, None, 1015.0).reason == "partition"
    assert not model.perfect
    open_ended = Faults.model_validate({"partitions": [{"ids": [2]}]})
    assert model.apply_command(open_ended, sent_s=50.0) is None
    assert model.config.partitions == (Partition(frozenset({2}), 50.0, math.inf),)
    assert model.config.loss == 0.25  # fields not given stay
    never_heals = Faults.model_validate({"partitions": [{"ids": [1], "end_s": None}]})
    assert model.apply_command(never_heals, sent_s=5.0) is None  # end_s null: open-ended too
    assert model.config.partitions == (Partition(frozenset({1}), 5.0, math.inf),)


@pytest.mark.parametrize(
    ("body", "loc"),
    [({"loss": 3.0}, "loss"), ({"jitter": 1}, "jitter"), ({"partitions": [7]}, "partitions.0")],
)
def test_a_bad_faults_command_body_never_becomes_a_command(body: dict[str, Any], loc: str) -> None:
    with pytest.raises(ValidationError) as caught:
        Faults.model_validate(body)
    assert ".".join(str(part) for part in caught.value.errors()[0]["loc"]) == loc


def test_a_faults_command_the_config_refuses_changes_nothing_and_says_why() -> None:
    model = FaultModel(FaultConfig(loss=0.1))
    unchecked = Faults.model_construct(loss=3.0)  # skips validation: FaultConfig is the last guard
    assert unchecked.model_fields_set == {"loss"}
    error = model.apply_command(unchecked, sent_s=0.0)
    assert error is not None and error.startswith("bad faults:") and "outside [0, 1]" in error
    assert model.config == FaultConfig(loss=0.1)
    assert model.apply_command(Faults.model_validate({"loss": 0.0}), sent_s=0.0) is None and model.perfect
