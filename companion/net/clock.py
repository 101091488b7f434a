"""The swarm clock: the one time base of a swarm's bus nodes, companions and ground station.

Simulated swarm time runs `speedup` times the wall clock from a shared epoch, so every node
of one swarm derives the same round schedule and the bus's replay windows agree across
processes, whatever the speedup.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class SwarmClock:
    """Simulated swarm time: `speedup` times the wall clock, anchored at a shared epoch."""

    epoch_s: float
    speedup: float = 1.0
    wall: Callable[[], float] = time.time

    def __call__(self) -> float:
        return self.epoch_s + (self.wall() - self.epoch_s) * self.speedup
