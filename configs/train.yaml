# AR-EAPO training recipe (recipes/train.py).
# The default is our best recipe in one run: `python recipes/train.py` trains the pendubot's one-run recipe
# (configs/recipe/pendubot_one_run.yaml, 40M frames: the shipped policy's fine-tune chain as schedules over frames,
# docs/training.md#one-run-presets-experimentacrobot_one_run-experimentpendubot_one_run); `robot=acrobot` the acrobot's
# (configs/recipe/acrobot_one_run.yaml, with the uptime bonus from 30M; recipe=acrobot_one_run_no_bonus without it).
#   recipe=none                the config groups alone: the ICRA 2025 report's configuration (Table I of the authors'
#                              report, docs/algorithm.md#hyperparameters), 30M frames
#   robot=acrobot recipe=none  the report's acrobot run
#   env=icra2025_var4          Table I's "reset noise variance 4.0" (σ = 2) instead of the text's σ = 6.0 (with recipe=none)
#   +experiment=iros2024       the IROS 2024 (AR-EAPO v2) preset: algo=iros2024 env=iros2024
#   +experiment=smoke          end-to-end in < 1 min on 2 CPU cores
#   +experiment=acrobot_hardware / pendubot_hardware / acrobot_hardware_randomized   the ICRA 2025 hardware stage
#   +experiment=acrobot_one_run / pendubot_one_run   the default recipe of that robot, as a preset
#                              (algo.lr, algo.tau, env.p_trunc, env.reward.* may follow schedules: docs/training.md)
#   --multirun seed=1,2,3      a seed sweep (one hydra job per seed)
defaults:
  - robot: pendubot
  - algo: icra2025
  - env: icra2025
  - collector: single
  - logger: wandb
  - device: cpu
  - _self_
  - recipe: ${robot}_one_run   # schedules and settings on top of the groups (configs/recipe/); none: the groups alone

seed: 0          # seeds torch / numpy / python and the env's reset and truncation generators
resume: null     # path of a training checkpoint (.pt) to continue from. The composed config must equal the
                 #   checkpoint's except eval.*, checkpoint.*, logger.*, progress_bar, run_name,
                 #   device.num_threads and algo.total_frames (raise it to train longer); its schedules are the
                 #   checkpoint's. Ctrl-C / SIGTERM writes checkpoints/last.pt and prints the resume command
init_from: null  # fine-tuning: path of a training checkpoint whose actor, critic, Adam moments, estimator gains and
                 #   observation statistics start this run. The config may differ (same network sizes, encoding and
                 #   normalisation); the env, RNGs and optimiser hyperparameters are this run's. Frames, iterations and
                 #   wall time continue from the checkpoint's (raise algo.total_frames above them); not with resume
run_name: ${robot.name}_${algo.name}_${env.name}_seed${seed}

eval:
  # Periodic evaluation of the deterministic policy (tanh(μ)) through the ICRA 2025 protocol
  # (areapo_torchrl.evaluation: RealAI score, batched over `seeds`); the best score selects checkpoints/best.pt,
  # as the report did.
  kind: realai           # realai | mean_reward (deterministic rollout in the training env; cheap)
  interval_frames: 2_000_000   # evaluate every N frames (0: only at the end). One 3-seed, 60 s evaluation takes
                               #   ~10-20 s on 2 CPU cores: 15 of them add ~5 % to a 30M-frame run
  seeds: [0, 1, 2]       # disturbance/reset seeds of the protocol, one batched trial each
  protocol: sim_2025     # the ICRA 2025 simulation protocol (60 s, dt 0.002, 15 random resets)
  duration: null         # seconds per trial; null = the protocol's own (60 s). Shortened only by the smoke run
  mean_reward_steps: 1000  # rollout length of the mean_reward evaluation (10 s at dt = 0.01)
  at_end: true           # evaluate once more after the last iteration

checkpoint:
  dir: checkpoints             # under the run dir: last.pt (periodic and final), best.pt (best evaluation)
  interval_frames: 2_000_000   # write last.pt every N frames (0: only at the end)
  keep: false                  # also keep each periodic one as kept/<frames>.pt (to choose among them later:
                               #   recipes/select_checkpoint.py; true in the hardware and one-run presets)

progress_bar: true     # tqdm bar with frames, frames/s and the last evaluation score

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${run_name}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}_${run_name}
  job:
    chdir: false
