# Default: torchrl's direct (single-process) Collector over ONE batched env of algo.num_envs envs.
# For a cheap analytic simulator this is the fastest choice on CPU (docs/training.md#collectors).
name: single
num_workers: 1
