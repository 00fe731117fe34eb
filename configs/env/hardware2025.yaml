# ICRA 2025 hardware stage (docs/hardware_stage.md): the shipped policies' MDP (env=icra2025_trig: (cos, sin)
# angles) on the hardware plant, with the authors' hardware-controller interface and the protocol's velocity limit.
# The per-robot values come from robot.hardware (configs/robot/*.yaml). Evaluate with eval.protocol=hardware_2025.
defaults:
  - icra2025_trig
  - _self_

name: hardware2025
plant: ${robot.hardware.plant}            # design_C.1/model_1.0: motor inertia, damping b = 0.001, Coulomb cf = (0.16, 0.12)
passive_torque_limit: ${robot.hardware.passive_torque_limit}   # 0.5 N m: torque limits [0.5, 6] acrobot, [6, 0.5] pendubot
substeps: 5               # RK4 at dt/5 = 0.002 s, the evaluation plant's step: one RK4 step of 0.01 s is unstable on the
                          #   Coulomb-friction term cf·arctan(100 q̇) near q̇ = 0 (slow motion never stops; docs/hardware_stage.md)
max_velocity: ${robot.hardware.max_velocity}                   # velocity scaling 20 (acrobot) / 25 (pendubot) rad/s
p_trunc: 0.01             # mean episode 100 steps: the shipped policies' fine-tune value (docs/results.md, step 5)
velocity_limit:           # the protocol forces a reset above 20 rad/s (and aborts the run above 25)
  limit: 20.0
  terminate: true
  penalty: 10.0           # ≈ 10 steps hanging down (r ≈ −α·100π² ≈ −1 per step); the ablation chooses
