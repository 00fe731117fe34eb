# AR-EAPO for the ICRA 2025 hardware stage (env=hardware2025; docs/hardware_stage.md): Table I (algo=icra2025) with
# the two settings of the authors' hardware-stage checkpoints (data/policies/design_C.1/model_1.0/*/V3_AR_EAPO:
# log_std_init 1.0, 84M frames acrobot / 58M pendubot), with the learning rate annealed over the second half of 40M frames.
defaults:
  - icra2025
  - _self_

name: hardware2025
log_std_init: 1.0         # pre-tanh log σ at init: the authors' hardware checkpoints (0.5 for the simulation stage)
lr:                       # Table I's 5e-4 for the first half, then annealed to 5e-5: the shipped simulation policies
  kind: cosine            #   gained most from a lower lr late in training (docs/results.md, steps 7-8)
  start: 5.0e-4
  end: 5.0e-5
  begin: 20_000_000
  until: 40_000_000
total_frames: 40_000_000  # (the authors' hardware runs: 58M pendubot to 84M acrobot frames, at a constant lr)
