"""The separation rule measured on flown positions: the closest pair and the violations.

Two airborne aircraft are separated when they are at least `safe_distance_m` apart
horizontally OR `vertical_separation_m` apart vertically (DESIGN.md, "Safety contracts"). A
pair violates the rule at an instant when it is closer than both. `SeparationMonitor` is fed
the airborne aircraft's positions at each instant (a lockstep tick, a telemetry broadcast) and
keeps, over the whole flight and per command:

- the closest pair by the rule: the pair with the least *separation ratio*
  max(h / safe_distance_m, v / vertical_separation_m) (h horizontal, v vertical distance, m;
  a ratio below 1 is a violation; a zero minimum makes its term infinite: any distance meets
  it), with h, v and the instant; the first instant and the lowest pair win ties;
- the violations as episodes: one per pair per run of consecutive observations in violation
  (a pair that closes, opens and closes again counts twice), and the pair-seconds spent in
  violation. Overall an episode counts once; per command it counts in every command that was
  in effect at some observation of it.

Pure: no clock, no I/O; the caller passes the time and the command in effect.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from companion.planning.types import FloatArray

Pair = tuple[int, int]


@dataclass(frozen=True, slots=True)
class PairDistances:
    """The pairs of one instant (indices a < b into the positions given) and their squared
    horizontal and vertical distances (m^2)."""

    a: np.ndarray
    b: np.ndarray
    horizontal2_m2: np.ndarray
    vertical2_m2: np.ndarray


@dataclass(slots=True)
class SeparationFigures:
    """The rule's figures over some span of the flight (the whole of it, or one command's)."""

    ratio: float = math.inf  # the closest pair's separation ratio (< 1: violated)
    closest_pair: Pair | None = None
    horizontal_m: float | None = None
    vertical_m: float | None = None
    at_s: float | None = None
    episodes: set[int] = field(default_factory=set)  # ids of the violation episodes seen
    violation_pair_s: float = 0.0  # pair-seconds in violation

    def report(self) -> dict[str, Any]:
        """The JSON figures (`report.json`'s `separation`, `GET /api/commands/{id}`)."""
        return {
            "closest_pair": None if self.closest_pair is None else list(self.closest_pair),
            "horizontal_m": self.horizontal_m,
            "vertical_m": self.vertical_m,
            "ratio": None if math.isinf(self.ratio) else self.ratio,
            "at_s": self.at_s,
            "violations": len(self.episodes),
            "violation_pair_s": self.violation_pair_s,
        }


class SeparationMonitor:
    """The separation rule's closest pair and violation episodes over a flight, per command."""

    def __init__(self, safe_distance_m: float, vertical_separation_m: float) -> None:
        self.safe_distance_m = safe_distance_m
        self.vertical_separation_m = vertical_separation_m
        self.overall = SeparationFigures()
        self.by_command: dict[int, SeparationFigures] = {}
        self._ongoing: dict[Pair, int] = {}  # pair in violation at the last observation -> episode
        self._episodes = 0
        self._last_s: float | None = None
        self._triu: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        # 1 / minimum; a zero minimum is met by any distance: its term is infinite (None when
        # either is, so the ratio is infinite: with one minimum 0 no pair can violate both)
        self._inv_safe: float | None = None
        self._inv_vertical: float | None = None
        self.set_minimums(safe_distance_m, vertical_separation_m)

    def set_minimums(self, safe_distance_m: float, vertical_separation_m: float) -> None:
        """New minimums (a scenario started): from the next observation on, figures kept."""
        self.safe_distance_m = safe_distance_m
        self.vertical_separation_m = vertical_separation_m
        self._inv_safe = 1.0 / safe_distance_m if safe_distance_m > 0.0 else None
        self._inv_vertical = 1.0 / vertical_separation_m if vertical_separation_m > 0.0 else None
        self._ongoing = {}

    @property
    def violations(self) -> int:
        """Violation episodes over the whole flight."""
        return self._episodes

    def command(self, command_id: int) -> SeparationFigures:
        """One command's figures (empty until an observation is attributed to it)."""
        return self.by_command.setdefault(command_id, SeparationFigures())

    def observe(
        self,
        now_s: float,
        ids: Sequence[int] | np.ndarray,
        positions: FloatArray,
        command_id: int | None = None,
    ) -> PairDistances | None:
        """One instant: `ids` (ascending) of the airborne aircraft and their (k, 3) positions
        (x east, y north, altitude up; m); `command_id` the command in effect, if any. Returns
        the pairs' distances (None with fewer than two aircraft), for the caller's own checks."""
        dt = 0.0 if self._last_s is None else max(now_s - self._last_s, 0.0)
        self._last_s = now_s
        k = len(ids)
        if k < 2:
            self._ongoing = {}
            return None
        a, b = self._pairs(k)
        p = np.asarray(positions, dtype=float)
        d = p[a] - p[b]
        h2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]
        dv = d[:, 2]
        pairs = PairDistances(a, b, h2, dv * dv)
        h, v = np.sqrt(h2), np.abs(dv)
        if self._inv_safe is None or self._inv_vertical is None:  # a zero minimum: nobody is too close
            ratio = np.full(len(a), np.inf)
        else:
            ratio = np.maximum(h * self._inv_safe, v * self._inv_vertical)
        q = int(np.argmin(ratio))
        best = float(ratio[q])
        spans = [self.overall] if command_id is None else [self.overall, self.command(command_id)]
        for span in spans:
            if best < span.ratio:
                span.ratio, span.at_s = best, now_s
                span.closest_pair = (int(ids[a[q]]), int(ids[b[q]]))
                span.horizontal_m, span.vertical_m = float(h[q]), float(v[q])
        violating = np.flatnonzero(ratio < 1.0) if best < 1.0 else ()
        ongoing: dict[Pair, int] = {}
        for c in violating:
            pair = (int(ids[a[c]]), int(ids[b[c]]))
            episode = self._ongoing.get(pair)
            if episode is None:
                episode = self._episodes
                self._episodes += 1
            ongoing[pair] = episode
            for span in spans:
                span.episodes.add(episode)
                span.violation_pair_s += dt
        self._ongoing = ongoing
        return pairs

    def _pairs(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        if k not in self._triu:
            a, b = np.triu_indices(k, 1)
            self._triu[k] = (a, b)
        return self._triu[k]
