"""What can go wrong on the swarm bus, and how a scenario or a "faults" command says so.

`FaultConfig` is plain data (the default is a perfect network); `FaultConfig.from_dict`
parses a scenario `network:` block or a "faults" command body into one, naming the key in
every error so a bad scenario is fixed at its source. The decisions live in `faults`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

AGENT_SIDE_KEYS = frozenset({"dead_reckoning"})  # scenario network keys for the agent, not the channel
SPEC_KEYS = frozenset(
    {
        "loss",
        "loss_by_round",
        "delay_ms",
        "jitter_ms",
        "topology",
        "range_m",
        "links",
        "partitions",
        "bursts",
        "duplicate",
    }
)
BURST_KEYS = frozenset({"mean_burst_frames", "bad_share", "bad_loss"})
LINK_KEYS = frozenset({"between", "from", "to", "loss"})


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

    @classmethod
    def from_dict(cls, spec: Mapping[str, Any], base: FaultConfig | None = None) -> FaultConfig:
        """Parse a scenario `network:` block or a "faults" command body; given keys override `base`.

        Keys: loss, loss_by_round [p0, p1, ...], delay_ms, jitter_ms, topology ("full" or
        "range"), range_m, duplicate p, bursts {mean_burst_frames, bad_share, bad_loss=1}
        (an empty block: no bursts), links [{"between": [a, b], "loss": p} (both directions)
        or {"from": a, "to": b, "loss": p} (one direction; it wins over a `between` of the
        same pair)], partitions [{"ids": [...], "start_s": t0, "end_s": t1}]; a None value
        counts as not given (except range_m: None is no range limit); AGENT_SIDE_KEYS are
        skipped. ValueError, naming the key, on anything else.
        """
        spec = {
            k: v for k, v in spec.items() if (v is not None or k == "range_m") and k not in AGENT_SIDE_KEYS
        }
        unknown = set(spec) - SPEC_KEYS
        if unknown:
            raise ValueError(f"unknown network fault keys {sorted(unknown)}; known: {sorted(SPEC_KEYS)}")
        changes: dict[str, Any] = {}
        try:
            for key, name in (("loss", "loss"), ("duplicate", "duplicate")):
                if key in spec:
                    changes[name] = _probability(key, spec[key])
            if "loss_by_round" in spec:
                changes["loss_by_round"] = tuple(
                    _probability(f"loss_by_round[{k}]", p)
                    for k, p in enumerate(_entries("loss_by_round", spec["loss_by_round"]))
                )
            for key, name in (("delay_ms", "delay_s"), ("jitter_ms", "jitter_s")):
                if key in spec:
                    changes[name] = _number(key, spec[key], at_least=0.0) / 1000.0
            changes.update(_topology(spec, base))
            if "links" in spec:
                changes["link_loss"] = _links(_entries("links", spec["links"]))
            if "partitions" in spec:
                changes["partitions"] = tuple(
                    _partition(f"partitions[{k}]", p)
                    for k, p in enumerate(_entries("partitions", spec["partitions"]))
                )
            if "bursts" in spec:
                changes["bursts"] = _bursts(spec["bursts"])
        except (KeyError, TypeError) as exc:
            raise ValueError(f"bad network fault spec: {exc!r}") from exc
        return replace(base or cls(), **changes)


def _number(key: str, value: Any, at_least: float | None = None, finite: bool = True) -> float:
    """`value` as a float (finite unless told, >= at_least when given); the error names `key`."""
    if isinstance(value, bool):
        raise ValueError(f"{key}: {value!r} is not a number")
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{key}: {value!r} is not a number") from None
    if math.isnan(x) or (finite and math.isinf(x)):
        raise ValueError(f"{key} {value!r} must be a finite number")
    if at_least is not None and x < at_least:
        raise ValueError(f"{key} {x:g} must be >= {at_least:g}")
    return x


def _probability(key: str, value: Any) -> float:
    p = _number(key, value)
    _check_probability(key, p)
    return p


def _node_id(key: str, value: Any) -> int:
    """A bus id 0..255 (an integer, possibly written as a whole float or a string of digits)."""
    try:
        i = int(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{key}: {value!r} is not a node id") from None
    if isinstance(value, bool) or (isinstance(value, float) and value != i) or not 0 <= i <= 255:
        raise ValueError(f"{key}: {value!r} is not a node id 0..255")
    return i


def _entries(key: str, value: Any) -> list[Any] | tuple[Any, ...]:
    """A list-valued key (an empty one, or a falsy value, means none)."""
    if not value:
        return ()
    if not isinstance(value, list | tuple):
        raise ValueError(f"{key}: expected a list, got {value!r}")
    return value


def _mapping(key: str, value: Any, known: frozenset[str], what: str) -> Mapping[str, Any]:
    """`value` as a mapping with only `known` keys (None values dropped: not given)."""
    if not isinstance(value, Mapping):
        raise ValueError(f"{key}: expected a mapping {what}, got {value!r}")
    unknown = set(value) - known
    if unknown:
        raise ValueError(f"{key}: unknown keys {sorted(unknown)}; known: {sorted(known)}")
    return {k: v for k, v in value.items() if v is not None}


def _topology(spec: Mapping[str, Any], base: FaultConfig | None) -> dict[str, Any]:
    """The range limit from topology and range_m; `topology: full` wins over any range_m."""
    changes: dict[str, Any] = {}
    topology = spec.get("topology", "full")
    if topology not in ("full", "range"):
        raise ValueError(f"topology {topology!r} is not 'full' or 'range'")
    if "range_m" in spec:
        changes["range_m"] = None if spec["range_m"] is None else _number("range_m", spec["range_m"])
    if topology == "full" and "topology" in spec:
        changes["range_m"] = None  # full connectivity whatever range_m says
    if topology == "range" and changes.get("range_m", base.range_m if base else None) is None:
        raise ValueError("topology 'range' needs range_m")
    return changes


def _links(entries: Iterable[Any]) -> dict[tuple[int, int], float]:
    """Directed link losses; a directed entry overrides a `between` one for its direction."""
    both: dict[tuple[int, int], float] = {}
    directed: dict[tuple[int, int], float] = {}
    pairs: tuple[tuple[int, int], ...]
    for k, entry in enumerate(entries):
        key = f"links[{k}]"
        link = _mapping(key, entry, LINK_KEYS, "{between: [a, b] or from: a, to: b; loss: p}")
        if "loss" not in link:
            raise ValueError(f"{key}: needs loss")
        loss = _probability(f"{key}.loss", link["loss"])
        if "between" in link and ("from" in link or "to" in link):
            raise ValueError(f"{key}: give between: [a, b] or from: a, to: b, not both")
        if "between" in link:
            ends = link["between"]
            if not isinstance(ends, list | tuple) or len(ends) != 2:
                raise ValueError(f"{key}.between: expected two ids [a, b], got {ends!r}")
            a, b = (_node_id(f"{key}.between", i) for i in ends)
            table, pairs = both, ((a, b), (b, a))
        elif "from" in link and "to" in link:
            a, b = _node_id(f"{key}.from", link["from"]), _node_id(f"{key}.to", link["to"])
            table, pairs = directed, ((a, b),)
        else:
            raise ValueError(f"{key}: needs between: [a, b] or from: a and to: b")
        if a == b:
            raise ValueError(f"{key}: a link joins two different ids, got {a} twice")
        for pair in pairs:
            if pair in table:
                raise ValueError(f"{key}: link {pair[0]} -> {pair[1]} given twice")
            table[pair] = loss
    return {**both, **directed}


def _partition(key: str, entry: Any) -> Partition:
    p = _mapping(key, entry, frozenset({"ids", "start_s", "end_s"}), "{ids: [...], start_s, end_s}")
    if "ids" not in p:
        raise ValueError(f"{key}: needs ids")
    ids = p["ids"]
    if isinstance(ids, str | bytes | Mapping) or not isinstance(ids, Iterable):
        raise ValueError(f"{key}.ids: expected a list of ids, got {ids!r}")
    start_s = _number(f"{key}.start_s", p.get("start_s", 0.0))
    end_s = _number(f"{key}.end_s", p.get("end_s", math.inf), finite=False)  # open-ended by default
    return Partition(frozenset(_node_id(f"{key}.ids", i) for i in ids), start_s, end_s)


def _bursts(value: Any) -> Bursts | None:
    """The bursts block; an empty one switches bursts off."""
    spec = _mapping("bursts", value, BURST_KEYS, "{mean_burst_frames, bad_share, bad_loss}")
    if not spec:
        return None
    missing = {"mean_burst_frames", "bad_share"} - set(spec)
    if missing:
        raise ValueError(f"bursts: needs {sorted(missing)}")
    return Bursts(
        _number("bursts.mean_burst_frames", spec["mean_burst_frames"]),
        _number("bursts.bad_share", spec["bad_share"]),
        _number("bursts.bad_loss", spec.get("bad_loss", 1.0)),
    )
