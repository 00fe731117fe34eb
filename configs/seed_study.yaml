# Reliability across training seeds (recipes/seed_study.py, areapo_torchrl.evaluation.seed_study,
# docs/training.md#reliability-across-training-seeds): one run dir per training seed -> a markdown table, JSON, a plot.
#   python recipes/seed_study.py robot=acrobot 'runs=[outputs/acrobot_seed0,outputs/acrobot_seed1]' output=study/acrobot.json
#   python recipes/seed_study.py robot=acrobot 'runs=[/work/runs/acrobot_one_run_seed*]' output=study/acrobot.json
defaults:
  - robot: acrobot             # the shared robot group (configs/robot/): robot=acrobot | robot=pendubot
  - evaluation_backend: default  # backend: local | ray, and ray.* (configs/evaluation_backend/default.yaml)
  - _self_
  - override hydra/job_logging: none     # no log files; the recipe prints
  - override hydra/hydra_logging: none

runs: ???                      # run dirs of recipes/train.py, one per training seed; a glob pattern expands (sorted)
checkpoint: best.pt            # each run's final policy, under <run dir>/checkpoints/: best.pt (the run chose it on its
                               #   own training-time evaluations, eval.seeds) | last.pt | kept/<name>.pt | selected:
                               #   the kept checkpoint recipes/select_checkpoint.py chose on the selection seeds
                               #   (<run dir>/checkpoint_selection_<protocol>.json, same protocol and duration)
recorded: []                   # earlier studies' <output>.json: their runs join this study as they were scored (not
                               #   again), e.g. when their run dirs are gone; same robot, protocol, checkpoint,
                               #   duration and seed sets. With recorded, runs may be left out
reuse: true                    # checkpoint=selected: take the scores the selection recorded where the seeds are the same
protocol: sim_2025             # sim_2025 | hardware_2025; the runs must have been evaluated under it during training
selection_seeds: 10            # seeds choices may be made on: a list, or a count n for seeds 0..n-1
held_out_seeds: [10, 11, 12, 13, 14, 15, 16, 17, 18, 19]   # reported, never chosen on: disjoint from selection_seeds
                               #   and from the runs' eval.seeds
threshold: null                # the score each run is timed to; null: levels[protocol][robot]
levels:                        # the default thresholds
  sim_2025:                    # the ICRA 2025 report's AR-EAPO scores (Tables II/III)
    acrobot: 0.667
    pendubot: 0.752
  hardware_2025:               # the authors' hardware weights (v3hw) under hardware_2025, seeds 0-9 (docs/hardware_stage.md)
    acrobot: 0.570
    pendubot: 0.700
duration: null                 # simulated seconds per trial; null = the protocol's 60 s
device: cpu                    # cpu | cuda
threads: 1                     # torch intra-op threads (null: torch's default)
output: outputs/seed_study/${robot.name}.json   # relative to the current directory (outputs/ is git-ignored);
                               # everything; also <stem>.md (the README table) and <stem>.png (all learning curves)
progress: true                 # tqdm bar per evaluation

hydra:
  job:
    chdir: false               # paths stay relative to where you run the command
  output_subdir: null          # no .hydra/ folder
  run:
    dir: .                     # no outputs/<date>/ folder
