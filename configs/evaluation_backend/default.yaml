# @package _global_
# Where the evaluation recipes (evaluate, select_checkpoint, seed_study) simulate their trials (docs/distributed.md,
# "Sharded evaluation"): in this process, or split over Ray tasks with the same per-seed scores.
backend: local                 # local (one batched simulation) | ray: the seeds split over Ray tasks, merged into
                               #   the same results (pip install -e ".[distributed]"; docs/distributed.md)
ray:                           # backend=ray only
  shards: null                 # Ray tasks (contiguous blocks of seeds); null: one per CPU of the Ray cluster
  num_cpus_per_shard: 1
  init_config:                 # ray.init() arguments when no Ray runtime is up yet
    address: null              #   null: $RAY_ADDRESS, a `ray start` cluster here, else a new local instance;
                               #   local: always a new local instance; auto: join the running cluster
    num_cpus: null             #   local instance only: CPUs it offers (null: all of this machine's)
