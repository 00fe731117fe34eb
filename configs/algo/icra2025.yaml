# AR-EAPO hyperparameters of the ICRA 2025 report: Table I of the authors' report
# (docs/algorithm.md#hyperparameters, with the other sources). "Table I" below means that table; #anchors are
# sections of docs/algorithm.md.
name: icra2025

# --- average-reward entropy GAE (AREntropyGAE, #estimator)
tau: 1.5                  # temperature τ of the entropy reward e = −τ log π (Table I; the checkpoints record 1.0)
                          #   tau and lr may follow a schedule over frames, e.g. {kind: cosine, start: 5e-4,
                          #   end: 5e-5} (constant | linear | cosine | steps: docs/training.md)
lmbda: 0.8                # reward GAE λ (Table I)
entropy_lmbda: 0.6        # entropy GAE λ_e (Table I); null = same as lmbda
gain_step_size: 0.01      # gain step size η of the bias-corrected ρ update, once per batch (Table I, #gain-update)

# --- loss (AREAPOLoss, #loss)
clip_epsilon: 0.05        # PPO clip range ε (Table I)
critic_coeff: 0.25        # value-loss coefficient ("vf. coef."): weight of MSE(V_r) (Table I)
entropy_critic_coeff: 0.5 # EAPO c2: weight of MSE(V_e) inside the value loss: V_e gets critic_coeff·c2 (Table I)
normalize_advantage: true # per-minibatch normalisation of Â = Â_r + Â_e (Table I "adv. minibatch norm.")
entropy_coeff: 0.0        # entropy-bonus weight: 0, entropy enters only through Â_e (#loss, every source)

# --- optimiser (#networks, #loss)
lr: 5.0e-4                # Adam learning rate, constant (Table I); or a schedule (docs/training.md)
adam_eps: 1.0e-5          # SB3's PPO default (#networks; the released optimiser states)
max_grad_norm: 10.0       # global grad-norm clip over actor + critic (Table I)
target_kl: null           # SB3's target_kl: a batch's epochs stop at the first minibatch with approx-KL > 1.5 ·
                          #   target_kl (null: never, Table I and the authors' runs; docs/training.md#kl-early-stop)
critic_warmup_until: 0    # frame count (absolute, as a schedule's `at`) before which only the critics learn: for
                          #   init_from=pretrained:<name>, whose critic starts afresh (docs/training.md#fine-tuning-a-shipped-policy)

# --- networks (#networks; report text "policy [256, 256], value [512, 512], ReLU")
policy_hidden_sizes: [256, 256]
critic_hidden_sizes: [512, 512]
activation: relu
log_std_init: 0.5         # initial pre-tanh log σ of the state-dependent std head (Table I "log std. init.")
log_prob: sb3             # squashed-Gaussian log-prob numerics: sb3 (as the authors) | torchrl (TanhNormal)

# --- data
num_envs: 64              # parallel envs in the one batched training env (Table I "num. envs.")
rollout_steps: 128        # steps per env per batch: 64 × 128 = 8192 frames per iteration (Table I)
epochs: 6                 # passes over each batch (Table I "num. epochs")
minibatch_size: 1024      # minibatch size, sampled without replacement: 8 per epoch (Table I "batch size")
total_frames: 30_000_000  # report text: "30M frames per run; first convergence near 20M"
