# The fault campaign's process-crash levels: aircraft 6 lost, or companion 3 restarted 5 s later,
# 30 s into the switch (3 scenes x 2 levels x 7 seeds = 42 runs).
scenarios: [campaign/switch.yaml, campaign/switch-avoid.yaml, campaign/switch-drop.yaml]
seeds: 7
axes:
  process_faults:
    - [{at_s: 30, aircraft: 6, fault: aircraft_lost}]
    - [{at_s: 30, aircraft: 3, fault: companion_restart, restart_after_s: 5}]
run: {hold_s: 25, max_time_s: 1800}
timeout_s: 600
success: {formation_error_m: 10, arrival_spread_s: 0.3}
