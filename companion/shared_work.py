"""Work the companions of one process share: the lockstep runtime's one cache, passed in.

In lockstep every companion runs in one process. Each node receives the same decoded message
object (companion/net/memory.py verifies and decodes a frame once for all receivers), so n
nodes reading a part of n entries (a beacon's heard list, a Plan's round-0 poses) cost n^2 per
message where n would do; and on a good radio every complete member plans the same swarm from
the same poses: n plans of the whole swarm where one does. The readings and the planner are
pure, so the first result serves them all and no result changes by a bit.

The lockstep runtime makes one `SharedWork` per run and gives it to every `CompanionAgent` it
builds. The live runtime gives none: each companion then reads and plans for itself and holds
no state beyond its own; nothing in the companion is cached process-wide.
"""

from __future__ import annotations

import copy
import pickle
from collections.abc import Callable

from companion.net.once import Once
from companion.planning.types import Pose
from companion.rounds import poses_from_body
from companion.swarm_plan import SwarmPlan, Task, plan_swarm

PLANS_MAX = 8  # distinct plans kept (the commands and re-plans of the last few seconds)
PARTS_MAX = 4096  # received parts kept per reading (all forgotten together when full)


class SharedWork:
    """Plans and message readings computed once for every companion of one lockstep run.

    Results are shared: a plan is handed out as a deep copy (each caller may change its own),
    a reading as the one object (read it, never change it)."""

    def __init__(self, plans_max: int = PLANS_MAX, parts_max: int = PARTS_MAX) -> None:
        self.plans_max = plans_max
        self.heard_ages: Once[dict[int, float]] = Once(dict, parts_max)  # a beacon's heard list: peer -> age
        self.poses_in: Once[dict[int, Pose] | None] = Once(poses_from_body, parts_max)  # a Plan's poses
        self.plans_computed = 0
        self.plans_reused = 0
        self._plans: dict[bytes, tuple[SwarmPlan, float]] = {}  # pickled inputs -> (plan, seconds it took)

    def plan_swarm(
        self, task: Task, poses: dict[int, Pose], complete: bool, timer: Callable[[], float]
    ) -> tuple[SwarmPlan, float]:
        """`plan_swarm`, computed once per distinct input, and the seconds computing it took.

        Each caller gets its own deep copy (15x cheaper than planning 100 aircraft) and the
        computing time, which is what it reports as planning_ms. Inputs that differ in any bit
        are a miss, never a wrong plan; failures are not kept."""
        key = pickle.dumps((task, sorted(poses.items()), complete))
        hit = self._plans.get(key)
        if hit is None:
            t = timer()
            plan = plan_swarm(task, poses, complete)
            hit = (plan, timer() - t)
            self.plans_computed += 1
            if len(self._plans) >= self.plans_max:
                self._plans.pop(next(iter(self._plans)))
            self._plans[key] = hit
        else:
            self.plans_reused += 1
        return copy.deepcopy(hit[0]), hit[1]
