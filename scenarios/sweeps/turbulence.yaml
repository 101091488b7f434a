# Formation quality in turbulence (docs/scenario.md, `environment`): paper 6.1 scene 1 (assemble an
# inverted V, switch to a V) and 6.2 scene 1 (avoid an obstacle field in sub-formations) in still
# air and in light, moderate (MIL-HDBK-1797: severity index 4, 30 kt at 20 ft) and severe JSBSim
# turbulence, with and without a 5 m/s side wind: 2 x 4 x 2 x 50 = 800 runs. hold_s 30: each
# command's formation is measured at completion and over 30 s of hold.
scenarios: [../paper/paper-6.1-scene1.yaml, ../paper/paper-6.2-scene1.yaml]
seeds: 50
axes:
  environment.turbulence:
    - null
    - {severity: light}
    - {severity: moderate}
    - {severity: severe}
  run.wind_north_mps: [0.0, 5.0]
run: {hold_s: 30, max_time_s: 2400}
timeout_s: 900
success: {formation_error_m: 10}  # every command: 6.2 scene 1 has one (a `command: 1` would fail it)
