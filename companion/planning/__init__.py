"""Pure formation-planning maths (no I/O, no clock reads): formations, consensus, synchronised
routes, obstacle avoidance, and the baselines the paper compares with."""
