# torchrl's MultiSyncCollector: num_workers processes, each holding a batched env of algo.num_envs / num_workers
# envs; every iteration waits for all workers and concatenates their frames (algo.num_envs × algo.rollout_steps).
# Worth it only when the env, not the SGD update, is the bottleneck (e.g. a slower plant or a GPU learner).
# Each worker keeps its own observation-normalisation statistics; the checkpoint and the policy bundle take
# worker 0's. Resume restores weights, optimiser, gains, normaliser and RNG, but workers restart their episodes.
# Beyond one machine: collector=ray (torchrl's RayCollector, the same split over Ray actors), docs/distributed.md.
name: multi_sync
num_workers: 2
