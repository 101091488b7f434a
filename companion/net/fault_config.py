"""What can go wrong on the swarm bus: the fault model's configuration as plain data.

`FaultConfig` (the default is a perfect network) is what `faults.FaultModel` decides with; a
scenario's `network:` block or a "faults" command (`companion.net.commands.Network`, the one
schema) builds it with `Network.fault_config()`. The decisions live in `faults`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field


def _check_probability(key: str, p: float) -> None:
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"{key} {p} outside [0, 1]")


@dataclass(frozen=True, slots=True)
class Partition:
    """Ids cut off from all others during [start_s, end_s)."""

    ids: frozenset[int]
    start_s: float = 0.0
    end_s: float = math.inf

    def cuts(self, a: int, b: int, now_s: float) -> bool:
        return self.start_s <= now_s < self.end_s and ((a in self.ids) != (b in self.ids))


@dataclass(frozen=True, slots=True)
class Bursts:
    """Bursty loss: every directed link is a two-state (Gilbert-Elliott) chain, good or bad.

    Given as what a user can reason about rather than as transition probabilities: the mean
    run of consecutive frames sent in the bad state (`mean_burst_frames`, >= 1) and the
    long-run share of frames sent in it (`bad_share`). A good spell must average at least one
    frame, so bad_share <= mean / (mean + 1). In the bad state a frame is lost with
    `bad_loss` instead of the configured loss; in the good state the configured loss holds.
    """

    mean_burst_frames: float
    bad_share: float
    bad_loss: float = 1.0

    def __post_init__(self) -> None:
        mean = self.mean_burst_frames
        if not (math.isfinite(mean) and mean >= 1.0):
            raise ValueError(f"bursts.mean_burst_frames {mean} must be a finite number >= 1")
        _check_probability("bursts.bad_share", self.bad_share)
        _check_probability("bursts.bad_loss", self.bad_loss)
        if self.bad_share > mean / (mean + 1.0):
            raise ValueError(
                f"bursts.bad_share {self.bad_share} too large for mean_burst_frames {mean}: at most "
                f"{mean / (mean + 1.0):.4g}, else good spells would average under one frame"
            )

    @property
    def leave_bad(self) -> float:
        """The chance the next frame is good after a bad one: 1 / mean burst length."""
        return 1.0 / self.mean_burst_frames

    @property
    def enter_bad(self) -> float:
        """The chance the next frame is bad after a good one, so the long-run bad share holds:
        share = enter / (enter + leave)."""
        return min(1.0, self.bad_share * self.leave_bad / (1.0 - self.bad_share))


@dataclass(frozen=True, slots=True)
class FaultConfig:
    """What can go wrong on the bus; the default is a perfect network."""

    loss: float = 0.0
    loss_by_round: tuple[float, ...] = ()
    link_loss: Mapping[tuple[int, int], float] = field(default_factory=dict)  # directed (sender, receiver)
    delay_s: float = 0.0
    jitter_s: float = 0.0
    partitions: tuple[Partition, ...] = ()
    range_m: float | None = None
    bursts: Bursts | None = None
    duplicate: float = 0.0  # chance a delivered frame is delivered a second time

    def __post_init__(self) -> None:
        _check_probability("loss", self.loss)
        for k, p in enumerate(self.loss_by_round):
            _check_probability(f"loss_by_round[{k}]", p)
        for (a, b), p in self.link_loss.items():
            _check_probability(f"link_loss[{a}, {b}]", p)
        _check_probability("duplicate", self.duplicate)
        for key, value in (("delay", self.delay_s), ("jitter", self.jitter_s)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{key} {value} must be a finite number >= 0")
        if self.range_m is not None and not self.range_m > 0:
            raise ValueError("range_m must be positive")
