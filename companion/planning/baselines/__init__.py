"""Baselines the paper compares with: classical consensus formation control (consensus_control,
Table 6) and sparse grid A* for obstacle avoidance (grid_astar, Fig. 24)."""
