# torchrl's Ray collector (Collector(backend="ray", sync=True) -> RayCollector): num_workers Ray actors, each a
# direct Collector over a batched env of algo.num_envs / num_workers envs (seeded like multi_sync's workers); every
# iteration waits for all of them and stacks their frames (algo.num_envs x algo.rollout_steps). The learner stays
# in the driver; new weights reach the actors through Ray's object store after each update.
# Each worker keeps its own observation-normalisation statistics; the checkpoint and the policy bundle take
# worker 0's, and a resume pushes them (and the restored weights) back to every worker. Workers restart their
# episodes on resume. Needs the extra: pip install -e ".[distributed]". See docs/distributed.md.
name: ray
num_workers: 2             # Ray collector actors (must divide algo.num_envs)
num_cpus_per_worker: 1     # Ray CPUs reserved per actor (it also sets the actor's torch threads)
num_gpus_per_worker: 0     # Ray GPUs per actor (fractions allowed); the learner's device is device.name
memory_per_worker: null    # bytes of Ray memory reserved per actor; null reserves none
connect_timeout_s: 300     # how long the learner waits for the actors to join torchrl's weight-sync process group
                           #   (torchrl 0.15 waits 60 s, too short where actors start slowly on a busy machine)
ray_init_config:           # arguments of ray.init(), used only when no Ray runtime is up in the process yet
  address: null            #   null: Ray's default ($RAY_ADDRESS, else a `ray start` cluster on this machine, else a
                           #   new local instance); local: always a new local instance; auto: join the running
                           #   cluster (an error if none); ray://<head>:10001: Ray Client to a remote head
  num_cpus: null           #   local instance only: CPUs it offers (null: all of this machine's)
  include_dashboard: false
