# Evaluate a controller under the AI Olympics 2025 protocol (recipes/evaluate.py, areapo_torchrl.evaluation).
#   python recipes/evaluate.py robot=acrobot policy=<spec> seeds=[0,1,2] schedule=official output=results/acrobot.json
defaults:
  - robot: acrobot             # the shared robot group (configs/robot/): robot=acrobot | robot=pendubot
  - evaluation_backend: default  # backend: local | ray, and ray.* (configs/evaluation_backend/default.yaml)
  - _self_
  - override hydra/job_logging: none     # no log files; the recipe prints
  - override hydra/hydra_logging: none

# zero | lqr | pretrained:<robot> | path/to/released.npz (the authors' v2/v3 and two-output hardware v3hw weights) |
#   path/to/checkpoint.pt (policy bundle under "policy"); another file is an error naming it
policy: pretrained:${robot.name}
seeds: [0]                     # a list of seeds, or a count n for seeds 0..n-1
schedule: official             # official (= np.random.seed(s) before the official evaluator) | torch
protocol: sim_2025             # sim_2025 | hardware_2025
duration: 60.0                 # simulated seconds per trial (the resets stay where the 60 s protocol puts them)
device: cpu                    # cpu | cuda | null
threads: null                  # torch intra-op threads (null: torch's default)
output: outputs/evaluate/${robot.name}_${protocol}.json   # relative to the current directory (outputs/ is git-ignored);
                               #   plots are saved next to it
progress: true                 # tqdm bar: simulated seconds per second and the running score
plots:
  enabled: true                # <output stem>_timeseries.png (best trial) and <output stem>_scores.png
  max_recorded_trials: 100     # keep time series of at most this many trials (the best of them is plotted)
gif:
  enabled: false               # <output stem>_best.gif, an animation of the best trial (pillow, no ffmpeg)
  fps: 20
  start: 0.0                   # [s]
  duration: 10.0               # [s] of simulated time; null = the whole trial

hydra:
  job:
    chdir: false               # paths stay relative to where you run the command
  output_subdir: null          # no .hydra/ folder
  run:
    dir: .                     # no outputs/<date>/ folder
