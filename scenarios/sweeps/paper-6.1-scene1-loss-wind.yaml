# The study of docs/sweep.md: paper 6.1 scene 1 (assemble an inverted V, switch to a V), the switch
# judged against uniform frame loss and a steady side wind, 10 seeds a point (4 x 2 x 10 = 80 runs).
# hold_s 10 instead of swarm run's 60: the switch is still measured at completion and over 10 s.
scenarios: [../paper/paper-6.1-scene1.yaml]
seeds: 10
axes:
  network.loss: [0.0, 0.1, 0.2, 0.3]
  run.wind_north_mps: [0.0, 5.0]
run: {hold_s: 10, max_time_s: 1800}
timeout_s: 600
success: {formation_error_m: 10, command: 1}
