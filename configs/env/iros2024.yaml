# IROS 2024 (AR-EAPO v2) training MDP: the published environment.py (docs/algorithm.md#training-mdp).
defaults:
  - icra2025
  - _self_

name: iros2024
reset_std: 0.01           # x0 ~ N(0, 0.01² I): hanging down, tiny noise
p_trunc: 0.001            # per-step random truncation
max_episode_steps: 1000   # and a 10 s step limit (expected episode ≈ 632 steps)
reward:
  q: [50.0, 50.0, 4.0, 2.0]   # Q = diag(50, 50, 4, 2)
  r: 1.0                      # torque penalty R = 1
max_velocity: 20.0        # v_max = 20 rad/s in the 2024 training yaml
