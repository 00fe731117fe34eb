# Parallel sweeps on Ray: hydra-ray-launcher's `ray` launcher (in the 'distributed' extra) with this project's
# defaults (no dashboard, one CPU per job):
#   python recipes/train.py --multirun seed=0,1,2 hydra/launcher=ray_sweep
# Every job of the sweep runs as a Ray task, at once as far as the CPUs go, in its own run dir
# (hydra.sweep.dir/hydra.sweep.subdir) with its own train.log, checkpoints and evaluations.csv.
# (`hydra/launcher=ray` is the plugin's config as it ships: the same launcher, Ray's defaults.)
# On a cluster (`ray start --head` on one node, `ray start --address=<head>:6379` on the others), run the same
# command on the head node with hydra.launcher.ray.init.address=auto. See docs/distributed.md.
defaults:
  - ray                    # the plugin's config: its schema and _target_ (RayLauncher)
  - _self_

ray:
  init:                    # ray.init() arguments of the sweep's driver
    address: null          #   null: $RAY_ADDRESS, a `ray start` cluster here, else a new local instance;
                           #   local: always a new local instance; auto: join the running cluster
    num_cpus: null         #   local instance only: CPUs it offers (null: all of this machine's)
    include_dashboard: false
  remote:                  # ray.remote() resources of each job
    num_cpus: 1            #   a job with collector=ray also needs its actors' CPUs (collector.num_workers ×
    num_gpus: 0            #   collector.num_cpus_per_worker): give the cluster that many more
