# No metrics logger (the progress bar and the hydra log still run).
backend: none
