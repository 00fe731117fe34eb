# Env (batched analytic simulator), networks and update on the first CUDA device.
name: cuda
num_threads: null
