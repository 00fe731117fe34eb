# Sweeps on a SLURM cluster: hydra-submitit-launcher's `submitit_slurm` (in the 'distributed' extra), one SLURM job
# per sweep job, each in its own run dir:
#   python recipes/train.py --multirun seed=0,1,2 hydra/launcher=slurm hydra.launcher.partition=<partition>
# Size timeout_min, cpus_per_task and mem_gb to your runs (a job that times out resumes with resume=<its last.pt>).
# `hydra/launcher=submitit_local` runs the same jobs as local processes (a dry run of the SLURM set-up).
defaults:
  - submitit_slurm         # the plugin's config: its schema and _target_
  - _self_

timeout_min: 480           # per job
cpus_per_task: 4
mem_gb: 8
gpus_per_node: 0
partition: null            # your cluster's partition
array_parallelism: 64      # at most this many jobs at once
