# ICRA 2025 MDP with Table I's "reset noise variance 4.0", i.e. σ = 2 (the text says σ = 6.0, env=icra2025).
defaults:
  - icra2025
  - _self_

name: icra2025_var4
reset_std: 2.0
