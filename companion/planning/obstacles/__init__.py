"""Formation obstacle avoidance (paper section 4): gates, channels, capacity, split, routes.

The entry point is `plan_avoidance` (avoidance.py); docs/obstacles.md describes the method.
"""

from companion.planning.obstacles.avoidance import AvoidancePlan, SubFormation, plan_avoidance
from companion.planning.obstacles.crossing import AvoidanceInfeasible
from companion.planning.obstacles.model import Area, Circle

__all__ = ["Area", "AvoidanceInfeasible", "AvoidancePlan", "Circle", "SubFormation", "plan_avoidance"]
