# Weights & Biases, OFFLINE (nothing ever waits on the network): the run is written under <run dir>/wandb/
# and can be uploaded later with `wandb sync <run dir>/wandb/offline-run-*`.
backend: wandb
project: areapo_torchrl
group: null
mode: offline            # the only mode: runs never touch the network (use logger=none for no logging)
