# Robustness to model error (recipes/robustness.py, areapo_torchrl.evaluation.robustness, docs/hardware_stage.md):
# each policy on a fixed set of perturbed plants under the hardware protocol.
#   python recipes/robustness.py robot=acrobot seeds=[0,1] output=robustness/acrobot.json
#   python recipes/robustness.py robot=pendubot policies=[pretrained:pendubot,lqr] labels=[ours,LQR]
defaults:
  - robot: acrobot             # the shared robot group (configs/robot/): robot=acrobot | robot=pendubot
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

policies:                      # controller specs: zero | lqr | pretrained:<robot> | *.npz | checkpoint *.pt
  - pretrained:${robot.name}
  - ../shared/reference/policies/ar_eapo_v3hw_${robot.name}.npz   # the authors' hardware weights (relative path)
  - lqr
labels: null                   # a name per policy for the table and plot; null = the spec (a file: its stem)
protocol: hardware_2025        # the simulated plant that gets perturbed is this protocol's (model 1.0)
seeds: [0, 1]                  # official schedules; every perturbation runs every seed (one batch per policy)
duration: 60.0                 # simulated seconds per trial
perturbations:                 # factors on the nominal values; one at a time at both ends of each range
  parameters: [m1, m2, r1, r2, I1, I2, Ir, b1, b2]   # masses, CoM distances, link and motor inertias, damping
  parameter_range: [0.8, 1.2]  # ±20 %; factors > 0
  friction_range: [0.5, 2.0]   # Coulomb friction cf1 and cf2 together; factors >= 0
  torque_gain_range: [0.8, 1.2]  # applied torque = gain · command; > 0
  delay_range: [0, 2]          # actuation delay in control steps (dt = 0.002 s), ints >= 0; each value but 0
  n_random: 0                  # extra plants with every parameter, friction, gain and delay drawn at once
  seed: 0                      # ... from numpy default_rng(seed): the set is fixed
threads: 1                     # torch intra-op threads (null: torch's default)
output: outputs/robustness/${robot.name}.json   # relative to the current directory (outputs/ is git-ignored);
                               # also <stem>.csv (one row per trial), <stem>.png (score vs perturbation), <stem>.md (table)
progress: true                 # tqdm bar per policy

hydra:
  job:
    chdir: false
  output_subdir: null
  run:
    dir: .
