# ICRA 2025 training MDP (Table I and the text of the authors' ICRA 2025 report; docs/algorithm.md#training-mdp).
name: icra2025
plant: null               # plant preset; null = the robot's (robot.plant: the simulation plant model 1.1)
dt: 0.01                  # training step [s]: the report does not give it; the published 2024 code trains at 0.01
integrator: rk4           # as the 2024 code (docs/algorithm.md#training-mdp)
substeps: 1               # integration steps of dt/substeps per env step, under the step's torque
reset_mean: [0.0, 0.0, 0.0, 0.0]   # s0 = hanging down, at rest (docs/algorithm.md#where-the-sources-disagree, 3)
reset_std: 6.0            # s0' ~ N(s0, σ²), σ = 6.0 (report text). Table I says "variance 4.0" (σ = 2):
                          #   env=icra2025_var4 or env.reset_std=2.0. A list of 4 floats gives a σ per state dim
p_trunc: 0.005            # per-step random truncation probability (Table I; mean episode 200 steps)
disturbance_reset:        # resets through the evaluation protocol's reset controller (DisturbanceReset); off here
  probability: 0.0        # p, or a schedule over frames: a reset continues, with probability p, from the ended episode's
                          #   last state pushed for one reset window towards a random target (docs/training.md#disturbance-resets)
  protocol: sim_2025      # whose reset controller: sim_2025 (0.2 s, PID 10/0.1/1) or hardware_2025 (1 s, PID 2/0/0.3)
max_episode_steps: null   # no step limit (null); the IROS 2024 env truncates at 1000
reward:                   # r = −α [(s−g)ᵀ Q (s−g) + R·τ²], angle errors wrapped to [−π, π)
  alpha: 0.001            # report
  q: [100.0, 100.0, 4.0, 2.0]   # Q = diag(100, 100, 4, 2) (report)
  r: 0.0                  # no torque penalty (report)
  goal: [3.141592653589793, 0.0, 0.0, 0.0]   # g = (π, 0, 0, 0): upright
  uptime_bonus: 0.0       # b: r += b·1[y_ee > h·(l1 + l2)], the score's "up" (UptimeBonus); 0 = off (report)
  uptime_height: 0.9      # h: the RealAI score's goal height, 0.45 m for design C.1
encoding: realaigym       # wrapped angles (q mod 2π − π)/π and normalised velocities (report "state"); or trig, or
                          #   trig_unwrapped (trig and q/3.5π: the winding, for position_limit)
passive_torque_limit: 0.0 # τ_p [N m]: 0 = one action, on the actuated joint; > 0 = one action per joint, the passive
                          #   joint's motor up to τ_p (the hardware controllers: 0.5)
velocity_limit:           # the hardware protocol's limit on |q̇| as a training signal (VelocityLimit); off here
  limit: null             # v̄ [rad/s]: a step to max|q̇| > v̄ is a violation; null = no limit. Bound and penalty may be
                          #   schedules (inf = off, e.g. {kind: steps, values: [.inf, 20.0], at: [f1]}; docs/training.md)
  terminate: true         # a violation sets terminated (not bootstrapped) and done
  penalty: 0.0            # c: r −= c on a violation
position_limit:           # the hardware protocol's limit on the unwrapped |q| (3.5π) as a training signal; off here
  limit: null             # q̄ [rad] (>= π), e.g. 10.995574287564276 = 3.5π; null = no limit. Episodes then start inside ±q̄
                          #   (angles moved by whole turns); use encoding=trig_unwrapped so the policy sees the winding.
                          #   Bound and penalty may be schedules, like the velocity limit's
  terminate: true         # a violation sets terminated (not bootstrapped) and done
  penalty: 0.0            # c: r −= c on a violation
randomization:            # domain randomisation (PlantRandomization): each env's plant drawn at every reset as factors
                          #   u ~ U[low, high] on the nominal plant, each joint apart; null = nominal. Off here
  preset: null            # a RANDOMIZATION_PRESETS name (robustness_2025: ±20 %, friction ×0.5-2) or null; the
                          #   fields below replace its entries where not null
  m: null                 # masses, e.g. [0.8, 1.2] (low > 0)
  r: null                 # centre-of-mass distances (low > 0)
  I: null                 # link inertias (low > 0)
  Ir: null                # motor inertia (low >= 0)
  b: null                 # viscous damping (low >= 0)
  cf: null                # Coulomb friction (low >= 0)
  torque_gain: null       # motor torque gain k (τ_applied = k·τ; low > 0)
  scale: 1.0              # s ∈ [0, 1], or a schedule over frames: draws u_s = 1 + s·(u − 1), 0 = the nominal plant
                          #   (docs/hardware_stage.md#randomisation-from-a-frame-on)
observation_noise:        # the policy sees state + N(0, σ²) (ObservationNoise), fresh every step; 0 = off
  angle_std: 0.0          # σ_q [rad]
  velocity_std: 0.0       # σ_q̇ [rad/s]
action_delay: 0           # k: each episode's actions act d ~ U{0..k} control steps late (ActionDelay); 0 = off
max_velocity: 30.0        # velocity normalisation v_max [rad/s]: the v3 (ICRA 2025) controllers use 30
normalize_observations: true   # running mean/var normalisation of the observation (SB3 VecNormalize; docs/algorithm.md#observation-normalisation)
obs_norm_eps: 1.0e-8      # VecNormalize epsilon
obs_norm_clip: 10.0       # VecNormalize clip
compile_dynamics: false   # the plant step as one torch.compile kernel (inductor: needs a C++ compiler; compiles at the
                          #   first step). The same maths fused, so results change at float rounding (docs/env_speed.md)
