# AR-EAPO for the ICRA 2025 hardware stage (env=hardware2025; docs/hardware_stage.md): Table I (algo=icra2025) with
# the two settings of the authors' hardware-stage checkpoints (data/policies/design_C.1/model_1.0/*/V3_AR_EAPO:
# log_std_init 1.0, 84M frames acrobot / 58M pendubot). The shipped simulation policies' fine-tune steps (docs/results.md:
# algo.tau 1.5 → 0.5 → 0.2 → 0.1, algo.lr 5e-4 → 1.5e-4 → 5e-5) apply on top, by init_from.
defaults:
  - icra2025
  - _self_

name: hardware2025
log_std_init: 1.0         # pre-tanh log σ at init: the authors' hardware checkpoints (0.5 for the simulation stage)
total_frames: 60_000_000  # the authors' hardware runs: 58M (pendubot) to 84M (acrobot) frames
