"""Fault decisions: loss rates for a seed, loss by round, bursts, duplicates, delay and jitter,
directed link loss, partitions, range; duplicates and reordering on UDP. The schema that
builds a FaultConfig (`commands.Network`, `Faults`) is tested in test_net_fault_schema.py."""

from __future__ import annotations

import asyncio
import itertools
import math
import random
from collections.abc import Iterable

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.net.commands import Faults, Network
from companion.net.faults import Bursts, FaultConfig, FaultModel, Partition
from companion.net.messages import Beacon
from companion.net.node import BusNode
from companion.net.udp import UdpBroadcastTransport

N = 20_000
KEY = b"fault-model-test-key-0123456"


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


# --- bursts (Gilbert-Elliott) ------------------------------------------------------------


def runs(flags: list[bool]) -> tuple[list[int], list[int]]:
    """Lengths of the complete runs of True and of False (the run cut off by the end left out)."""
    lengths = [(flag, len(list(run))) for flag, run in itertools.groupby(flags)]
    lengths = lengths[:-1]  # the last run may continue past the sample
    return [n for flag, n in lengths if flag], [n for flag, n in lengths if not flag]


def within(measured: float, expected: float, sd: float, sigmas: float = 6.0) -> bool:
    """Six standard deviations: a correct model misses this about once in 500 million checks."""
    return abs(measured - expected) <= sigmas * sd


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize(("mean", "share"), [(1.0, 0.3), (4.0, 0.2), (12.0, 0.5)])
def test_measured_bursts_match_the_mean_length_and_bad_share(seed: int, mean: float, share: float) -> None:
    bursts = Bursts(mean, share)  # bad_loss 1 and no other loss: a frame is lost exactly when bad
    model = FaultModel(FaultConfig(bursts=bursts), random.Random(seed))
    frames = 30_000
    lost: dict[tuple[int, int], list[bool]] = {(1, 2): [], (2, 1): []}
    for _ in range(frames):  # two directed links, interleaved: each keeps its own chain
        for link, seq in lost.items():
            seq.append(model.decide(*link, None, 0.0).dropped)
    leave, enter = bursts.leave_bad, bursts.enter_bad
    lam = 1.0 - leave - enter  # the chain's second eigenvalue: how correlated frames are
    for link, seq in lost.items():
        # long-run share: a Markov chain's sample mean has variance inflated by (1 + lam) / (1 - lam)
        share_sd = math.sqrt(share * (1 - share) / frames * (1 + lam) / (1 - lam))
        assert within(sum(seq) / frames, share, share_sd), (link, sum(seq) / frames)
        bad_runs, good_runs = runs(seq)
        # runs are independent geometric lengths with mean 1 / leave (bad) and 1 / enter (good)
        for lengths, p_end in ((bad_runs, leave), (good_runs, enter)):
            expected = 1.0 / p_end
            sd = math.sqrt((1.0 - p_end) / p_end**2 / len(lengths))
            assert within(sum(lengths) / len(lengths), expected, sd), (link, p_end, len(lengths))
            ones = sum(n == 1 for n in lengths) / len(lengths)  # geometric: P(length 1) = p_end
            assert within(ones, p_end, math.sqrt(p_end * (1 - p_end) / len(lengths))), (link, ones)
    assert model.decide(1, 2, None, 0.0).reason in ("", "burst")


def test_a_partial_bad_state_combines_with_the_good_states_loss() -> None:
    bursts = Bursts(5.0, 0.2, bad_loss=0.5)
    model = FaultModel(FaultConfig(loss=0.1, bursts=bursts), random.Random(4))
    reasons = [model.decide(1, 2, None, 0.0).reason for _ in range(N)]
    expected = {"burst": 0.2 * 0.5, "loss": 0.8 * 0.1}
    lam = 1.0 - bursts.leave_bad - bursts.enter_bad
    for reason, p in expected.items():
        inflated = 0.2 * 0.8 / N * (1 + lam) / (1 - lam)  # the share of bad frames is itself noisy
        sd = math.sqrt(p * (1 - p) / N + inflated)
        assert within(reasons.count(reason) / N, p, sd), (reason, reasons.count(reason) / N)
    assert model.loss_probability(1, 2, None, bad=True) == 0.5
    assert model.loss_probability(1, 2, None, bad=False) == pytest.approx(0.1)


@settings(max_examples=200, deadline=None)
@given(mean=st.floats(1.0, 1e6), fraction=st.floats(0.0, 1.0))
def test_burst_parameters_give_a_chain_with_that_bad_share(mean: float, fraction: float) -> None:
    share = fraction * mean / (mean + 1.0)  # every share a burst length allows
    bursts = Bursts(mean, share)
    assert 0.0 <= bursts.enter_bad <= 1.0 and 0.0 < bursts.leave_bad <= 1.0
    assert bursts.enter_bad / (bursts.enter_bad + bursts.leave_bad) == pytest.approx(share, abs=1e-9)
    with pytest.raises(ValueError, match="too large"):
        Bursts(mean, min(1.0, mean / (mean + 1.0) * 1.001 + 1e-9))


# --- duplication, directed loss, draw order ------------------------------------------------


def test_duplicates_arrive_twice_at_the_configured_rate_each_with_its_own_delay() -> None:
    model = FaultModel(FaultConfig(loss=0.5, duplicate=0.3, delay_s=0.1, jitter_s=0.05), random.Random(9))
    verdicts = [model.decide(1, 2, None, 10.0) for _ in range(N)]
    delivered = [v for v in verdicts if not v.dropped]
    assert all(v.times == () and v.again_at_s is None for v in verdicts if v.dropped)  # lost: no copy
    copies = [v for v in delivered if len(v.times) == 2]
    rate = len(copies) / len(delivered)
    assert within(rate, 0.3, math.sqrt(0.3 * 0.7 / len(delivered)), 5.0), rate
    assert all(10.1 <= t <= 10.15 for v in delivered for t in v.times)
    overtaking = sum(v.times[1] < v.times[0] for v in copies) / len(copies)
    assert 0.4 < overtaking < 0.6  # the copy's own jitter puts it before the original about half the time


def test_directed_link_loss_drops_only_one_direction() -> None:
    config = Network.model_validate({"links": [{"from": 1, "to": 2, "loss": 1.0}]}).fault_config()
    model = FaultModel(config, random.Random(2))
    assert all(model.decide(1, 2, None, 0.0).reason == "loss" for _ in range(200))
    assert not any(model.decide(2, 1, None, 0.0).dropped for _ in range(200))
    assert not any(model.decide(1, 3, None, 0.0).dropped for _ in range(200))
    links = [{"from": 1, "to": 2, "loss": 0.0}, {"from": 2, "to": 1, "loss": 0.4}]
    both = FaultModel(Network.model_validate({"links": links}).fault_config(), random.Random(2))
    assert not any(both.decide(1, 2, None, 0.0).dropped for _ in range(200))
    assert abs(drop_rate(both, sender=2, receiver=1) - 0.4) < tolerance(0.4)


class ScriptedRandom(random.Random):
    """Hands out the given numbers in order, so a test can say which draw decides what."""

    def __init__(self, draws: Iterable[float]) -> None:
        super().__init__(0)
        self.draws = list(draws)

    def random(self) -> float:
        return self.draws.pop(0)


def test_draws_come_in_the_documented_order() -> None:
    config = FaultConfig(loss=0.5, jitter_s=1.0, duplicate=0.5, bursts=Bursts(2.0, 0.5))
    # frame 1: burst 0.9 (good), loss 0.7 (kept), jitter 0.25, duplicate 0.1 (yes), copy's jitter 0.75
    # frame 2: burst 0.2 (good -> bad: enter_bad is 0.5), bad loss 0.99 (< 1: lost)
    # frame 3 on another link: burst 0.6 (good), loss 0.5 (kept), jitter 0.5, duplicate 0.5 (no)
    rng = ScriptedRandom([0.9, 0.7, 0.25, 0.1, 0.75, 0.2, 0.99, 0.6, 0.5, 0.5, 0.5])
    model = FaultModel(config, rng)
    assert model.decide(1, 2, None, 0.0).times == (0.25, 0.75)
    assert model.decide(1, 2, None, 0.0).reason == "burst"
    assert model.decide(2, 1, None, 0.0).times == (0.5,)
    assert rng.draws == []
    rng = ScriptedRandom([0.9])
    cut = FaultModel(Faults.model_validate({"partitions": [{"ids": [1]}]}).fault_config(config), rng)
    assert cut.decide(1, 2, None, 0.0).reason == "partition"
    assert rng.draws == []  # the chain still stepped for the frame the partition dropped


RICH = FaultConfig(
    loss=0.1,
    loss_by_round=(0.3,),
    link_loss={(1, 3): 0.5},
    jitter_s=0.2,
    duplicate=0.2,
    bursts=Bursts(3.0, 0.2, 0.8),
)


def verdicts(config: FaultConfig, seed: int, frames: int = 300) -> list[tuple[str, tuple[float, ...]]]:
    model = FaultModel(config, random.Random(seed))
    out = []
    for k in range(frames):
        v = model.decide(1 + k % 3, 1 + (k + 1) % 3, k % 2, 0.1 * k)
        out.append((v.reason, v.times))
    return out


def test_same_seed_same_verdicts_different_seed_different() -> None:
    assert verdicts(RICH, 5) == verdicts(RICH, 5)
    assert verdicts(RICH, 5) != verdicts(RICH, 6)


@settings(max_examples=60, deadline=None)
@given(
    loss=st.floats(0.0, 1.0),
    jitter_s=st.floats(0.0, 1.0),
    duplicate=st.floats(0.0, 1.0),
    burst=st.none() | st.tuples(st.floats(1.0, 20.0), st.floats(0.0, 1.0)),
    seed=st.integers(0, 2**32),
)
def test_any_config_is_reproducible_and_verdicts_are_well_formed(
    loss: float, jitter_s: float, duplicate: float, burst: tuple[float, float] | None, seed: int
) -> None:
    bursts = None if burst is None else Bursts(burst[0], burst[1] * burst[0] / (burst[0] + 1.0))
    config = FaultConfig(loss=loss, jitter_s=jitter_s, duplicate=duplicate, bursts=bursts)
    run = verdicts(config, seed, frames=50)
    assert run == verdicts(config, seed, frames=50)
    for reason, times in run:
        assert (reason == "") == (len(times) > 0) and len(times) <= 2
        assert reason in ("", "loss", "burst")
    for k, (_, times) in enumerate(run):
        assert all(0.1 * k <= t <= 0.1 * k + jitter_s for t in times)


def test_a_perfect_network_draws_nothing() -> None:
    rng = random.Random(1)
    state = rng.getstate()
    spec = {"loss": 0, "duplicate": 0, "bursts": None}
    model = FaultModel(Network.model_validate(spec).fault_config(), rng)
    assert model.perfect
    assert all(model.decide(1, 2, k % 2, float(k)).times == (float(k),) for k in range(100))
    assert FaultModel(FaultConfig(delay_s=0.1), rng).decide(1, 2, None, 0.0).times == (0.1,)  # fixed: no draw
    assert rng.getstate() == state


# --- the UDP transport (no socket: frames are handed to the protocol directly) -------------

ADDR = ("127.0.0.1", 47474)


def sealed(count: int) -> list[bytes]:
    node = BusNode(1, KEY, boot_s=0.0)
    return [node.seal(Beacon(1, 0.0, 0.0, 0.0, 300.0, 30.0, 0.0, 90.0, 0, k), 0.0) for k in range(count)]


def test_the_udp_transport_delivers_duplicates_and_reorders_by_jitter() -> None:
    async def scenario() -> None:
        frames = sealed(2)
        twice = UdpBroadcastTransport(2, faults=FaultModel(FaultConfig(duplicate=1.0)), clock=lambda: 0.0)
        twice.datagram_received(frames[0], ADDR)
        assert twice.receive_due() == [frames[0], frames[0]]
        # a seed whose first jitter is long (> 0.8 s) and second short (< 0.2 s): the second overtakes
        seed = next(s for s in range(1000) if (r := random.Random(s)).random() > 0.8 and r.random() < 0.2)
        faults = FaultModel(FaultConfig(jitter_s=1.0), random.Random(seed))
        late = UdpBroadcastTransport(3, faults=faults, clock=lambda: 0.0, speedup=5.0)
        for frame in frames:
            late.datagram_received(frame, ADDR)
        assert late.receive_due() == []  # both wait on timers
        assert [await late.recv(), await late.recv()] == [frames[1], frames[0]]
        late.close()

    asyncio.run(asyncio.wait_for(scenario(), 5.0))


def test_with_the_key_a_forged_frame_gets_no_timer_duplicate_or_duplicate_id_warning() -> None:
    """Under delay and duplication, only frames whose tag verifies are scheduled: forged ones (a
    wrong key, one flipped byte, one in the receiver's own name) are refused at once."""

    async def scenario() -> None:
        faults = FaultModel(FaultConfig(delay_s=5.0, duplicate=1.0), random.Random(1))
        rx = UdpBroadcastTransport(2, faults=faults, clock=lambda: 0.0, own_epoch=7, key=KEY)
        genuine = sealed(1)[0]
        wrong_key = BusNode(1, b"another-key-of-the-same-size-123", boot_s=0.0)
        beacons = [Beacon(1, 0.0, 0.0, 0.0, 300.0, 30.0, 0.0, 90.0, 0, k) for k in range(50)]
        forged = [wrong_key.seal(b, 0.0) for b in beacons]
        flipped = bytearray(genuine)
        flipped[-1] ^= 0x01
        in_our_name = BusNode(2, b"another-key-of-the-same-size-123", boot_s=99.0)
        impostor = in_our_name.seal(Beacon(2, 0.0, 0.0, 0.0, 300.0, 30.0, 0.0, 90.0, 0, 0), 0.0)
        for frame in [*forged, bytes(flipped), impostor]:
            rx.datagram_received(frame, ADDR)
        assert rx._timers == {} and rx.receive_due() == []
        assert rx.stats.rejected_by == {"bad_signature": 51}  # the impostor is dropped as our own echo
        rx.datagram_received(genuine, ADDR)
        assert len(rx._timers) == 2  # the genuine frame and its duplicate wait on their delay
        rx.close()

    asyncio.run(asyncio.wait_for(scenario(), 5.0))
