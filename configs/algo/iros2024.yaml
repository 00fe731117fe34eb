# AR-EAPO v2 (IROS 2024) preset: the IROS 2024 checkpoints' column of the hyperparameter table
# (docs/algorithm.md#hyperparameters), read from the released checkpoints. Use with env=iros2024 (or +experiment=iros2024).
defaults:
  - icra2025
  - _self_

name: iros2024
tau: 1.0                  # every released checkpoint records τ = 1.0 (the repo yaml has 2.0; docs/algorithm.md#where-the-sources-disagree, 1)
entropy_lmbda: null       # λ_e = None → λ = 0.8 in the checkpoints (repo yaml: 0.6)
log_std_init: -1.0        # IROS checkpoints and repo yaml (docs/algorithm.md#where-the-sources-disagree, 6)
total_frames: 50_000_000  # repo config.yaml (2024-08-25); the IROS checkpoints record ≈ 47-48M
