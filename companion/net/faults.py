"""Fault injection as a pure decision, shared by the in-memory and the UDP transport.

`FaultModel.decide(sender, receiver, round, now_s, positions)` answers for one frame on one
directed link: drop it (and why) or deliver it once or twice, at given times. Faults, in the
order applied (the configuration is in `fault_config`, its schema in `commands.Network`):

0. bursts: with `bursts`, the link's good/bad chain steps once per frame offered on it, even
   for a frame a partition or the range then drops (bursts are a property of the link's
   frame sequence); the link's first frame starts bad with the long-run bad share;
1. partitions: a set of ids cut off from everyone else during [start_s, end_s); links inside
   the set and outside it still work, and the cut heals at end_s;
2. range: with `range_m`, a link exists only while both ends are within range_m metres
   (ids without a known position, such as the ground station, are not range-limited);
3. loss: in the bad state of a burst `bursts.bad_loss` ("burst"), else probability
   `loss_by_round[round]` for a frame of that communication round (the paper's 18 % in
   event k = 0 then 9 % in k = 1), else `loss` ("loss"); combined with a directed per-link
   `link_loss` as independent losses: p = 1 - (1 - p_base) (1 - p_link);
4. delay: delivered at now_s + delay_s + U(0, jitter_s); jitter larger than the spacing of
   frames reorders them;
5. duplication: with probability `duplicate` the frame is delivered a second time, the copy
   with its own delay and jitter (so it may overtake the original).

Randomness comes only from the injected random.Random, one draw per step that has
something to decide, in the order above, so a seed fixes every decision; a perfect
configuration draws nothing.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping
from dataclasses import dataclass

from companion.net.commands import Faults
from companion.net.fault_config import Bursts, FaultConfig, Partition

Positions = Mapping[int, tuple[float, float]]

__all__ = [
    "PERFECT",
    "Bursts",
    "FaultConfig",
    "FaultModel",
    "Partition",
    "Positions",
    "Verdict",
]


@dataclass(frozen=True, slots=True)
class Verdict:
    """Deliver at `deliver_at_s` (and again at `again_at_s` for a duplicate), or drop
    (deliver_at_s None) for `reason`."""

    deliver_at_s: float | None
    reason: str = ""
    again_at_s: float | None = None

    @property
    def dropped(self) -> bool:
        return self.deliver_at_s is None

    @property
    def times(self) -> tuple[float, ...]:
        """Every delivery of the frame: none (dropped), the original, or original and copy."""
        if self.deliver_at_s is None:
            return ()
        if self.again_at_s is None:
            return (self.deliver_at_s,)
        return (self.deliver_at_s, self.again_at_s)


PERFECT = FaultConfig()


class FaultModel:
    """Applies a FaultConfig with a seeded random source; replace `config` to change faults live.

    Burst state is kept per directed link and survives a config change (the chain carries on
    with the new parameters), so a live "faults" command does not restart every burst.
    """

    def __init__(self, config: FaultConfig | None = None, rng: random.Random | None = None) -> None:
        self.config = config or FaultConfig()
        self.rng = rng if rng is not None else random.Random(0)
        self._bad: dict[tuple[int, int], bool] = {}  # link -> in the bad state after its last frame

    def loss_probability(self, sender: int, receiver: int, round_: int | None, bad: bool = False) -> float:
        """The chance a frame of `round_` is lost on link sender -> receiver (`bad`: in a burst)."""
        c = self.config
        if bad and c.bursts is not None:
            p_base = c.bursts.bad_loss
        elif round_ is not None and 0 <= round_ < len(c.loss_by_round):
            p_base = c.loss_by_round[round_]
        else:
            p_base = c.loss
        p_link = c.link_loss.get((sender, receiver), 0.0)
        return 1.0 - (1.0 - p_base) * (1.0 - p_link)

    def in_range(self, sender: int, receiver: int, positions: Positions) -> bool:
        """Whether a range-limited link exists between the two ids now."""
        c = self.config
        if c.range_m is None or sender not in positions or receiver not in positions:
            return True
        (xa, ya), (xb, yb) = positions[sender], positions[receiver]
        return math.hypot(xa - xb, ya - yb) <= c.range_m

    def burst_step(self, sender: int, receiver: int, bursts: Bursts) -> bool:
        """Step the link's chain for one frame (one draw); True when the frame is sent bad."""
        u = self.rng.random()
        was_bad = self._bad.get((sender, receiver))
        if was_bad is None:  # the link's first frame: bad with the long-run share
            bad = u < bursts.bad_share
        elif was_bad:
            bad = u >= bursts.leave_bad
        else:
            bad = u < bursts.enter_bad
        self._bad[(sender, receiver)] = bad
        return bad

    def apply_command(self, faults: Faults, sent_s: float) -> str | None:
        """Change the faults as a live "faults" command says (the fields it gives override the
        current ones); partition windows count from the command's sending, `sent_s`, on the bus
        clock. None when applied, else why not (the faults stay as they were)."""
        try:
            self.config = faults.fault_config(self.config, since_s=sent_s)
        except ValueError as exc:
            return f"bad faults: {exc}"
        return None

    @property
    def perfect(self) -> bool:
        """True when no fault is configured: every frame is delivered at once (the fast path)."""
        return self.config == PERFECT

    def decide(
        self, sender: int, receiver: int, round_: int | None, now_s: float, positions: Positions | None = None
    ) -> Verdict:
        """Drop or deliver (once or twice) one frame on the directed link sender -> receiver."""
        c = self.config
        bad = c.bursts is not None and self.burst_step(sender, receiver, c.bursts)
        if any(p.cuts(sender, receiver, now_s) for p in c.partitions):
            return Verdict(None, "partition")
        if not self.in_range(sender, receiver, positions or {}):
            return Verdict(None, "range")
        p = self.loss_probability(sender, receiver, round_, bad)
        if p > 0.0 and self.rng.random() < p:
            return Verdict(None, "burst" if bad else "loss")
        first = self._arrival(now_s)
        if c.duplicate > 0.0 and self.rng.random() < c.duplicate:
            return Verdict(first, again_at_s=self._arrival(now_s))
        return Verdict(first)

    def _arrival(self, now_s: float) -> float:
        c = self.config
        jitter = self.rng.uniform(0.0, c.jitter_s) if c.jitter_s > 0.0 else 0.0
        return now_s + c.delay_s + jitter
