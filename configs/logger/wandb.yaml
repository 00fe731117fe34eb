# Weights & Biases. mode offline (default; nothing ever waits on the network): the run is written under
# <run dir>/wandb/ and can be uploaded later with `wandb sync <run dir>/wandb/offline-run-*`.
backend: wandb
project: areapo_torchrl
group: null
mode: offline            # offline | online (streams to the wandb server: network + login) | disabled (no-op run)
