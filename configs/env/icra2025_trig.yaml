# ICRA 2025 MDP with the angles encoded as (cos q, sin q) instead of the report's wrapped (q mod 2π − π)/π, whose
# ±1 jump sits at q2 = 0, i.e. at the upright goal of both robots. The base configuration of the shipped policies
# (pretrained:acrobot, pretrained:pendubot, then fine-tuned with τ, p_trunc and reward overrides: docs/results.md);
# the only change from env=icra2025.
defaults:
  - icra2025
  - _self_

name: icra2025_trig
encoding: trig
