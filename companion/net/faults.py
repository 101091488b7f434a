"""Fault injection as a pure decision, shared by the in-memory and the UDP transport.

`FaultModel.decide(sender, receiver, round, now_s, positions)` answers for one frame on one
directed link: drop it (and why) or deliver it at time t. Faults, in the order applied:

1. partitions: a set of ids cut off from everyone else during [start_s, end_s); links inside
   the set and outside it still work, and the cut heals at end_s;
2. range: with `range_m`, a link exists only while both ends are within range_m metres
   (ids without a known position, such as the ground station, are not range-limited);
3. loss: probability `loss_by_round[round]` for a frame of that communication round (the
   paper's 18 % in event k = 0 then 9 % in k = 1), else `loss`; combined with a per-link
   `link_loss` as independent losses: p = 1 - (1 - p_round) (1 - p_link);
4. delay: delivered at now_s + delay_s + U(0, jitter_s).

Randomness comes only from the injected random.Random, so a seed fixes every decision.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

Positions = Mapping[int, tuple[float, float]]
AGENT_SIDE_KEYS = frozenset({"dead_reckoning"})  # scenario network keys for the agent, not the channel


@dataclass(frozen=True, slots=True)
class Partition:
    """Ids cut off from all others during [start_s, end_s)."""

    ids: frozenset[int]
    start_s: float = 0.0
    end_s: float = math.inf

    def cuts(self, a: int, b: int, now_s: float) -> bool:
        return self.start_s <= now_s < self.end_s and ((a in self.ids) != (b in self.ids))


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

    def __post_init__(self) -> None:
        for p in (self.loss, *self.loss_by_round, *self.link_loss.values()):
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"loss probability {p} outside [0, 1]")
        if not (self.delay_s >= 0.0 and self.jitter_s >= 0.0):
            raise ValueError("delay and jitter must be >= 0")
        if self.range_m is not None and not self.range_m > 0:
            raise ValueError("range_m must be positive")

    @classmethod
    def from_dict(cls, spec: Mapping[str, Any], base: FaultConfig | None = None) -> FaultConfig:
        """Parse a scenario `network:` block or a "faults" command body; given keys override `base`.

        Keys: loss, loss_by_round [p0, p1, ...], delay_ms, jitter_ms, topology ("full" or
        "range"), range_m, links [{"between": [a, b], "loss": p}] (both directions),
        partitions [{"ids": [...], "start_s": t0, "end_s": t1}]; a None value counts as not
        given (except range_m: None is no range limit); AGENT_SIDE_KEYS are skipped.
        ValueError on anything else.
        """
        known = {
            "loss",
            "loss_by_round",
            "delay_ms",
            "jitter_ms",
            "topology",
            "range_m",
            "links",
            "partitions",
        }
        spec = {
            k: v for k, v in spec.items() if (v is not None or k == "range_m") and k not in AGENT_SIDE_KEYS
        }
        unknown = set(spec) - known
        if unknown:
            raise ValueError(f"unknown network fault keys {sorted(unknown)}; known: {sorted(known)}")
        changes: dict[str, Any] = {}
        try:
            if "loss" in spec:
                changes["loss"] = float(spec["loss"])
            if "loss_by_round" in spec:
                changes["loss_by_round"] = tuple(float(p) for p in spec["loss_by_round"] or ())
            if "delay_ms" in spec:
                changes["delay_s"] = float(spec["delay_ms"]) / 1000.0
            if "jitter_ms" in spec:
                changes["jitter_s"] = float(spec["jitter_ms"]) / 1000.0
            if spec.get("topology", "full") not in ("full", "range"):
                raise ValueError(f"topology {spec['topology']!r} is not 'full' or 'range'")
            if "range_m" in spec:
                changes["range_m"] = None if spec["range_m"] is None else float(spec["range_m"])
            if spec.get("topology") == "full":
                changes["range_m"] = None  # full connectivity whatever range_m says
            if (
                spec.get("topology") == "range"
                and changes.get("range_m", base.range_m if base else None) is None
            ):
                raise ValueError("topology 'range' needs range_m")
            if "links" in spec:
                links: dict[tuple[int, int], float] = {}
                for link in spec["links"] or ():
                    a, b = (int(i) for i in link["between"])
                    links[(a, b)] = links[(b, a)] = float(link["loss"])
                changes["link_loss"] = links
            if "partitions" in spec:
                changes["partitions"] = tuple(
                    Partition(
                        frozenset(int(i) for i in p["ids"]),
                        float(p.get("start_s", 0.0)),
                        float(p.get("end_s", math.inf)),
                    )
                    for p in spec["partitions"] or ()
                )
        except (KeyError, TypeError) as exc:
            raise ValueError(f"bad network fault spec: {exc!r}") from exc
        return replace(base or cls(), **changes)


@dataclass(frozen=True, slots=True)
class Verdict:
    """Deliver at `deliver_at_s`, or drop (deliver_at_s None) for `reason`."""

    deliver_at_s: float | None
    reason: str = ""

    @property
    def dropped(self) -> bool:
        return self.deliver_at_s is None


PERFECT = FaultConfig()


class FaultModel:
    """Applies a FaultConfig with a seeded random source; replace `config` to change faults live."""

    def __init__(self, config: FaultConfig | None = None, rng: random.Random | None = None) -> None:
        self.config = config or FaultConfig()
        self.rng = rng if rng is not None else random.Random(0)

    def loss_probability(self, sender: int, receiver: int, round_: int | None) -> float:
        """The chance a frame of `round_` is lost on link sender -> receiver."""
        c = self.config
        p_round = (
            c.loss_by_round[round_] if round_ is not None and 0 <= round_ < len(c.loss_by_round) else c.loss
        )
        p_link = c.link_loss.get((sender, receiver), 0.0)
        return 1.0 - (1.0 - p_round) * (1.0 - p_link)

    def in_range(self, sender: int, receiver: int, positions: Positions) -> bool:
        """Whether a range-limited link exists between the two ids now."""
        c = self.config
        if c.range_m is None or sender not in positions or receiver not in positions:
            return True
        (xa, ya), (xb, yb) = positions[sender], positions[receiver]
        return math.hypot(xa - xb, ya - yb) <= c.range_m

    def apply_command(self, body: Mapping[str, Any], sent_s: float) -> str | None:
        """Change the faults as a live "faults" command says (the keys given override the current
        ones); partition windows count from the command's sending, `sent_s`, on the bus clock.
        None when applied, else why not (the faults stay as they were)."""
        spec = dict(body)
        try:
            if spec.get("partitions"):
                spec["partitions"] = [
                    {**p, "start_s": sent_s + float(p.get("start_s", 0.0)),
                     "end_s": sent_s + float(p.get("end_s", math.inf))}
                    for p in spec["partitions"]
                ]  # fmt: skip
            self.config = FaultConfig.from_dict(spec, base=self.config)
        except (ValueError, TypeError, AttributeError) as exc:
            return f"bad faults: {exc}"
        return None

    @property
    def perfect(self) -> bool:
        """True when no fault is configured: every frame is delivered at once (the fast path)."""
        return self.config == PERFECT

    def decide(
        self, sender: int, receiver: int, round_: int | None, now_s: float, positions: Positions | None = None
    ) -> Verdict:
        """Drop or deliver one frame on the directed link sender -> receiver."""
        c = self.config
        if any(p.cuts(sender, receiver, now_s) for p in c.partitions):
            return Verdict(None, "partition")
        if not self.in_range(sender, receiver, positions or {}):
            return Verdict(None, "range")
        p = self.loss_probability(sender, receiver, round_)
        if p > 0.0 and self.rng.random() < p:
            return Verdict(None, "loss")
        jitter = self.rng.uniform(0.0, c.jitter_s) if c.jitter_s > 0.0 else 0.0
        return Verdict(now_s + c.delay_s + jitter)
