# Acrobot: torque on the elbow (joint 2), the shoulder is passive.
name: acrobot
plant: design_C.1/model_1.1   # RealAIGym plant preset of the ICRA 2025 simulation stage (docs/realaigym.md#parameter-sets)
hardware:                     # what env=hardware2025 uses for this robot (the authors' ICRA 2025 hardware controller)
  plant: design_C.1/model_1.0 # the hardware-stage plant: motor inertia, damping, Coulomb friction
  max_velocity: 20.0          # velocity scaling v_max [rad/s] of the hardware controller (acrobot 20)
  passive_torque_limit: 0.5   # the passive shoulder's motor gets up to 0.5 N m: torque limits [0.5, 6]
