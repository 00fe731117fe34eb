# Where the env, networks and update run.
name: cpu
num_threads: null        # torch intra-op threads; null = torch's default (all cores)
