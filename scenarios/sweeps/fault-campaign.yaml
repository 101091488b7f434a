# benchmarks/fault_campaign.py as a sweep: three of its four scenes at its twelve network levels,
# seeds 1..7 (3 x 12 x 7 = 252 runs). Its two process-crash levels are fault-campaign-crashes.yaml;
# what a SPEC cannot express (the preempt scene, per-level targets) is in docs/sweep.md.
scenarios: [campaign/switch.yaml, campaign/switch-avoid.yaml, campaign/switch-drop.yaml]
seeds: 7
axes:
  network:
    - {loss: 0.0}
    - {loss: 0.0, delay_ms: 150, jitter_ms: 100}
    - {loss: 0.05}
    - {loss: 0.05, delay_ms: 150, jitter_ms: 100}
    - {loss: 0.10}
    - {loss: 0.10, delay_ms: 150, jitter_ms: 100}
    - {loss: 0.20}
    - {loss: 0.20, delay_ms: 150, jitter_ms: 100}
    - {loss: 0.30}
    - {loss: 0.30, delay_ms: 150, jitter_ms: 100}
    - {topology: random, loss_by_round: [0.18, 0.09]}
    - {loss: 0.05, bursts: {mean_burst_frames: 4, bad_share: 0.1, bad_loss: 1.0}}
run: {hold_s: 25, max_time_s: 1800}
timeout_s: 600
success: {formation_error_m: 10, arrival_spread_s: 0.3}
