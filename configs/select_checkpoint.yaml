# Choose a run's checkpoint on selection seeds (recipes/select_checkpoint.py, areapo_torchrl.evaluation.checkpoint_selection,
# docs/training.md#choosing-a-checkpoint): score every kept checkpoint (checkpoint.keep=true), choose the best mean,
# then score the chosen one on the held-out seeds.
#   python recipes/select_checkpoint.py run=/work/runs/acrobot_hw protocol=hardware_2025 min_frames=40000000
defaults:
  - robot: null                # the shared robot group (configs/robot/): robot=acrobot | robot=pendubot; null: the
                               #   checkpoints' own robot
  - evaluation_backend: default  # backend: local | ray, and ray.* (configs/evaluation_backend/default.yaml)
  - _self_
  - override hydra/job_logging: none     # no log files; the recipe prints
  - override hydra/hydra_logging: none

run: ???                       # a run dir of recipes/train.py with checkpoints/kept/<frames>.pt
protocol: null                 # sim_2025 | hardware_2025; null: the run's training-time eval.protocol
min_frames: null               # the frame range of the candidates (null: no bound)
max_frames: null
selection_seeds: 10            # the seeds the choice is made on: a list, or a count n for seeds 0..n-1
held_out_seeds: [10, 11, 12, 13, 14, 15, 16, 17, 18, 19]   # never chosen on: disjoint from selection_seeds
score_held_out: true           # score the chosen checkpoint on held_out_seeds (after the choice)
duration: null                 # simulated seconds per trial; null = the protocol's 60 s
device: cpu                    # cpu | cuda
threads: 1                     # torch intra-op threads (null: torch's default)
output: null                   # JSON; null: <run>/checkpoint_selection_<protocol>.json. Also <stem>.md and <stem>.png
reuse: true                    # take unchanged checkpoints' scores from an existing output (same settings)
progress: true                 # tqdm bar over the checkpoints, with the current and best score

hydra:
  job:
    chdir: false               # paths stay relative to where you run the command
  output_subdir: null          # no .hydra/ folder
  run:
    dir: .                     # no outputs/<date>/ folder
