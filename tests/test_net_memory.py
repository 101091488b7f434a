"""The in-memory medium with SwarmBus: same bytes, simulated time, seeded faults (loss, bursts,
duplicates, jitter that reorders, directed links, partitions, range), attacks."""

from __future__ import annotations

import itertools
import math
import random
from collections import Counter
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.net.bus import SwarmBus
from companion.net.commands import Network
from companion.net.faults import Bursts, FaultConfig, FaultModel, Partition, Verdict
from companion.net.memory import MemoryMedium
from companion.net.messages import Ack, Beacon, Command, Progress
from companion.net.stats import BusStats
from companion.net.wire import VERSION

KEY = b"memory-medium-test-key-0123"
JUNK = bytes([VERSION]) + b"not-a-frame"  # the current version, too short to be a frame


def beacon(aircraft_id: int, round_: int = 0, x_m: float = 0.0) -> Beacon:
    return Beacon(aircraft_id, 0.0, x_m, 0.0, 300.0, 30.0, 0.0, 90.0, 0, round_)


def swarm(
    n: int, config: FaultConfig | None = None, seed: int = 0
) -> tuple[MemoryMedium, dict[int, SwarmBus]]:
    medium = MemoryMedium(FaultModel(config, random.Random(seed)))
    return medium, {i: SwarmBus.memory(medium, node_id=i, key=KEY, boot_s=0.0) for i in range(1, n + 1)}


def test_a_broadcast_reaches_every_other_node_with_its_message_intact() -> None:
    _, buses = swarm(12)
    for i, bus in buses.items():
        bus.send(beacon(i, x_m=100.0 * i), 1.0)
    for i, bus in buses.items():
        got = bus.receive(1.0)
        assert sorted(env.sender_id for env in got) == [j for j in buses if j != i]
        assert all(env.message == beacon(env.sender_id, x_m=100.0 * env.sender_id) for env in got)
    total = BusStats.total(b.stats for b in buses.values())
    assert total.report() == {"sent": 12, "delivered": 132, "dropped": 0, "rejected": 0}


def test_ground_station_commands_and_aircraft_progress_flow_both_ways() -> None:
    medium, buses = swarm(3)
    gcs = SwarmBus.memory(medium, node_id=255, key=KEY, boot_s=0.0)
    command = Command(42, "switch", {"formation": {"shape": "v", "spacing_m": 100.0, "half_angle_deg": 45.0}})
    gcs.send(command, 2.0)
    for i, bus in buses.items():
        [env] = bus.receive(2.0)
        assert (env.sender_id, env.message) == (255, command)
        bus.send(Ack(i, 42), 2.1)
        bus.send(Progress(i, 42, "done", 2, {"formation_error_rms_m": 1.5, "arrival_spread_s": 0.2}), 2.2)
    got = gcs.receive(2.2)
    assert sorted((env.sender_id, type(env.message).__name__) for env in got) == sorted(
        [(i, "Ack") for i in buses] + [(i, "Progress") for i in buses]
    )


def test_delivery_waits_for_the_simulated_delay() -> None:
    medium, buses = swarm(2, FaultConfig(delay_s=0.25))
    buses[1].send(beacon(1), 10.0)
    assert buses[2].receive(10.2) == []
    assert medium.next_due_s() == pytest.approx(10.25)
    assert medium.deliver_due(10.1) == {}
    assert len(buses[2].receive(10.25)) == 1
    assert medium.next_due_s() is None


def test_jittered_frames_arrive_in_delivery_order_and_none_is_lost() -> None:
    medium, buses = swarm(2, FaultConfig(jitter_s=1.0), seed=3)
    for k in range(50):
        buses[1].send(beacon(1, round_=k), 5.0)
    due = medium.deliver_due(6.0)
    assert len(due[2]) == 50
    opened = (buses[2].node.open(f, 6.0) for f in due[2])
    rounds = [env.message.round for env in opened if env is not None and isinstance(env.message, Beacon)]
    assert sorted(rounds) == list(range(50)) and rounds != list(range(50))  # reordered, all accepted


def test_loss_by_round_through_the_medium_matches_the_paper_rates() -> None:
    _, buses = swarm(12, FaultConfig(loss_by_round=(0.18, 0.09)), seed=11)
    offered = {0: 0, 1: 0}
    delivered = {0: 0, 1: 0}
    for rep in range(100):
        for round_ in (0, 1):
            now_s = rep * 2.0 + round_
            for i, bus in buses.items():
                bus.send(beacon(i, round_), now_s)
            offered[round_] += 12 * 11
            delivered[round_] += sum(len(bus.receive(now_s)) for bus in buses.values())
    for round_, p in ((0, 0.18), (1, 0.09)):
        loss = 1.0 - delivered[round_] / offered[round_]
        assert abs(loss - p) < 5.0 * math.sqrt(p * (1 - p) / offered[round_]), (round_, loss)
    total = BusStats.total(b.stats for b in buses.values())
    assert total.dropped_by.keys() == {"loss"} and total.dropped + total.delivered == sum(offered.values())


def test_partitions_cut_then_heal() -> None:
    cut = Partition(frozenset({1, 2}), start_s=10.0, end_s=20.0)
    _, buses = swarm(4, FaultConfig(partitions=(cut,)))

    def heard_by_3(now_s: float) -> list[int]:
        for i in (1, 2, 4):
            buses[i].send(beacon(i), now_s)
        for i in (1, 2, 4):
            buses[i].receive(now_s)
        return sorted(env.sender_id for env in buses[3].receive(now_s))

    assert heard_by_3(5.0) == [1, 2, 4]
    assert heard_by_3(15.0) == [4]
    assert heard_by_3(25.0) == [1, 2, 4]
    assert buses[3].stats.dropped_by == {"partition": 2}


def test_range_limit_follows_positions_from_beacons_and_the_runtime() -> None:
    medium, buses = swarm(3, FaultConfig(range_m=1000.0))
    for i, x_m in ((1, 0.0), (2, 900.0), (3, 1950.0)):
        buses[i].send(beacon(i, x_m=x_m), 0.5)  # a beacon tells the medium where its sender is
    buses[1].transport.set_position(3, 0.0, 0.0)  # hearsay about others does not move them
    assert medium.positions == {1: (0.0, 0.0), 2: (900.0, 0.0), 3: (1950.0, 0.0)}
    for bus in buses.values():
        bus.receive(0.5)
    buses[1].send(beacon(1, x_m=0.0), 1.0)
    assert (len(buses[2].receive(1.0)), len(buses[3].receive(1.0))) == (1, 0)
    medium.positions[3] = (950.0, 0.0)  # the runtime may move a node directly
    buses[1].send(beacon(1), 2.0)
    assert (len(buses[2].receive(2.0)), len(buses[3].receive(2.0))) == (1, 1)
    assert buses[3].stats.dropped_by == {"range": 1}


@pytest.mark.parametrize(
    "config",
    [
        FaultConfig(loss=0.3, jitter_s=0.5),
        FaultConfig(jitter_s=0.5, duplicate=0.3, bursts=Bursts(3.0, 0.3), link_loss={(1, 2): 0.5}),
    ],
)
def test_same_seed_same_run(config: FaultConfig) -> None:
    def run(seed: int) -> list[tuple[int, int, int]]:
        _, buses = swarm(5, config, seed=seed)
        log = []
        for step in range(20):
            now_s = step * 0.5
            for i, bus in buses.items():
                bus.send(beacon(i, step), now_s)
            for i, bus in buses.items():
                log += [(step, i, env.sender_id) for env in bus.receive(now_s)]
        return log

    assert run(1) == run(1)
    assert run(1) != run(2)


def test_a_restarted_companion_rejoins_and_old_frames_stay_out() -> None:
    medium, buses = swarm(2)
    for k in range(30):
        buses[1].send(beacon(1, k), 25.0 + 0.2 * k)
    captured = medium.deliver_due(31.0)[2]
    assert all(buses[2].node.open(f, 31.0) is not None for f in captured) and len(captured) == 30
    buses[1].close()  # the process dies; a new one boots with a new epoch, counter 1
    reborn = SwarmBus.memory(medium, node_id=1, key=KEY, boot_s=32.0)
    buses[1].close()  # closing the dead port again does not detach the new one
    reborn.send(beacon(1, 0), 32.0)
    [env] = buses[2].receive(32.0)
    assert (env.sender_id, env.counter) == (1, 1)
    for frame in captured[-5:]:  # a replay of the previous boot, inside the time window
        medium.broadcast(1, frame, 33.0)
    assert buses[2].receive(33.0) == []
    assert buses[2].stats.rejected_by == {"old_epoch": 5}


def test_forged_and_tampered_frames_on_the_medium_are_rejected_and_counted() -> None:
    medium, buses = swarm(3)
    intruder = SwarmBus.memory(medium, node_id=7, key=b"not-the-swarm-key-at-all", boot_s=0.0)
    intruder.send(Command(1, "drop", {"aircraft": [1, 2, 3]}), 1.0)
    buses[1].send(beacon(1), 1.0)
    [env] = buses[3].receive(1.0)
    assert env.sender_id == 1 and buses[3].stats.rejected_by == {"bad_signature": 1}
    frame = buses[2].transport.receive_due(1.0)[1]  # 2's copy of aircraft 1's beacon
    tampered = bytearray(frame)
    tampered[30] ^= 0x01
    medium.broadcast(7, bytes(tampered), 1.1)
    medium.broadcast(7, frame, 1.2)  # replay of a genuine frame
    medium.broadcast(7, bytes([VERSION]) + b"garbage", 1.3)
    assert buses[3].receive(1.3) == []
    assert buses[3].stats.rejected_by == {"bad_signature": 2, "replayed": 1, "truncated": 1}
    assert buses[3].stats.report() == {"sent": 0, "delivered": 1, "dropped": 0, "rejected": 4}


def test_a_node_must_share_its_stats_with_its_transport() -> None:
    medium = MemoryMedium()
    bus = SwarmBus.memory(medium, node_id=1, key=KEY, boot_s=0.0)
    with pytest.raises(ValueError, match="share one BusStats"):
        SwarmBus(bus.node, medium.attach(2))


class CountingFaults(FaultModel):
    """A FaultModel that counts the extra copies it decides, per receiver."""

    def __init__(self, config: FaultConfig, rng: random.Random) -> None:
        super().__init__(config, rng)
        self.copies: Counter[int] = Counter()

    def decide(self, *args: Any, **kwargs: Any) -> Verdict:
        verdict = super().decide(*args, **kwargs)
        self.copies[args[1]] += max(0, len(verdict.times) - 1)  # args: sender, receiver, ...
        return verdict


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(2, 6),
    loss=st.floats(0.0, 1.0),
    jitter_s=st.floats(0.0, 2.0),
    duplicate=st.sampled_from([0.0, 0.3, 1.0]),
    bursty=st.booleans(),
    cut=st.frozensets(st.integers(1, 6), max_size=3),
    seed=st.integers(0, 2**16),
    steps=st.integers(1, 8),
)
def test_every_offered_frame_is_delivered_dropped_or_rejected_exactly_once(
    n: int,
    loss: float,
    jitter_s: float,
    duplicate: float,
    bursty: bool,
    cut: frozenset[int],
    seed: int,
    steps: int,
) -> None:
    config = FaultConfig(
        loss=loss,
        jitter_s=jitter_s,
        partitions=(Partition(cut, 1.0, 3.0),),
        duplicate=duplicate,
        bursts=Bursts(2.0, 0.3) if bursty else None,
    )
    faults = CountingFaults(config, random.Random(seed))
    medium = MemoryMedium(faults)
    buses = {i: SwarmBus.memory(medium, node_id=i, key=KEY, boot_s=0.0) for i in range(1, n + 1)}
    for step in range(steps):
        for i, bus in buses.items():
            bus.send(beacon(i, step), step * 0.5)
            medium.broadcast(i, JUNK, step * 0.5)
        for bus in buses.values():
            bus.receive(step * 0.5)
    for bus in buses.values():
        bus.receive(steps * 0.5 + 3.0)
    for i, bus in buses.items():
        s = bus.stats
        assert s.sent == steps
        # each (frame, receiver) pair once, plus once more for each duplicate copy
        assert s.delivered + s.dropped + s.rejected == 2 * steps * (n - 1) + faults.copies[i]
        # only the junk is refused, and a genuine frame's copy as a replay
        assert set(s.rejected_by) <= {"truncated", "replayed"}
        assert s.rejected_by["replayed"] <= faults.copies[i]
        assert set(s.dropped_by) <= {"loss", "burst", "partition"}


def rounds_heard(bus: SwarmBus, now_s: float) -> list[int]:
    return [env.message.round for env in bus.receive(now_s) if isinstance(env.message, Beacon)]


def test_jitter_wider_than_the_frame_spacing_reorders_frames_and_narrower_does_not() -> None:
    def arrival_order(jitter_s: float) -> list[int]:
        _, buses = swarm(2, FaultConfig(jitter_s=jitter_s), seed=5)
        heard: list[int] = []
        for k in range(100):  # one frame every 0.1 s, received every 0.1 s
            buses[1].send(beacon(1, round_=k), 0.1 * k)
            heard += rounds_heard(buses[2], 0.1 * k)
        heard += rounds_heard(buses[2], 10.5)
        assert buses[2].stats.rejected == 0  # out-of-order counters are within the replay window
        return heard

    wide = arrival_order(0.35)
    assert sorted(wide) == list(range(100))
    overtaken = sum(a > b for a, b in itertools.pairwise(wide))
    assert overtaken >= 10, overtaken
    assert arrival_order(0.05) == list(range(100))  # narrower than the spacing: order holds


def test_duplicates_reach_the_receiver_twice_and_the_copy_is_refused_as_a_replay() -> None:
    medium, buses = swarm(2, FaultConfig(duplicate=1.0, delay_s=0.1, jitter_s=0.05), seed=1)
    buses[1].send(beacon(1), 1.0)
    due = medium.deliver_due(2.0)[2]
    assert len(due) == 2 and due[0] == due[1]  # the same bytes, twice
    assert [buses[2].node.open(f, 2.0) is not None for f in due] == [True, False]
    assert buses[2].stats.rejected_by == {"replayed": 1}

    _, buses = swarm(3, FaultConfig(duplicate=0.25), seed=8)
    for k in range(400):
        buses[1].send(beacon(1, k), 1.0 + 0.01 * k)
    for i in (2, 3):
        assert sorted(rounds_heard(buses[i], 6.0)) == list(range(400))
        rate = buses[i].stats.rejected_by["replayed"] / 400
        assert abs(rate - 0.25) < 5.0 * math.sqrt(0.25 * 0.75 / 400), (i, rate)


def test_directed_link_loss_on_the_medium_cuts_one_direction_only() -> None:
    config = Network.model_validate({"links": [{"from": 1, "to": 2, "loss": 1.0}]}).fault_config()
    _, buses = swarm(3, config)
    for step in range(5):
        for i, bus in buses.items():
            bus.send(beacon(i, step), float(step))
        heard = {i: sorted(env.sender_id for env in bus.receive(float(step))) for i, bus in buses.items()}
        assert heard == {1: [2, 3], 2: [3], 3: [1, 2]}
    assert buses[2].stats.dropped_by == {"loss": 5}
    assert buses[1].stats.dropped == buses[3].stats.dropped == 0


def test_bursty_loss_on_the_medium_comes_in_runs_and_is_counted_as_burst() -> None:
    _, buses = swarm(2, FaultConfig(bursts=Bursts(8.0, 0.25)), seed=2)
    heard = []
    for k in range(4000):
        now_s = 1.0 + 0.002 * k
        buses[1].send(beacon(1, k), now_s)
        heard.append(bool(buses[2].receive(now_s)))
    gaps = [len(list(run)) for got, run in itertools.groupby(heard) if not got]
    assert buses[2].stats.dropped_by.keys() == {"burst"}
    assert 5.0 < sum(gaps) / len(gaps) < 11.0, gaps  # mean 8 over about 125 bursts: sd about 0.7
    assert 0.15 < buses[2].stats.dropped / 4000 < 0.35  # share 0.25, sd about 0.025 (correlated)


def test_a_perfect_medium_draws_nothing_from_the_rng() -> None:
    rng = random.Random(3)
    state = rng.getstate()
    medium = MemoryMedium(FaultModel(FaultConfig(), rng))
    buses = {i: SwarmBus.memory(medium, node_id=i, key=KEY, boot_s=0.0) for i in (1, 2, 3)}
    for k in range(20):
        for i, bus in buses.items():
            bus.send(beacon(i, k), 0.1 * k)
        assert all(len(bus.receive(0.1 * k)) == 2 for bus in buses.values())
    assert rng.getstate() == state
