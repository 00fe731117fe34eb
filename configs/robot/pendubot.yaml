# Pendubot: torque on the shoulder (joint 1), the elbow is passive.
name: pendubot
plant: design_C.1/model_1.1   # RealAIGym plant preset of the ICRA 2025 simulation stage (docs/realaigym.md#parameter-sets)
hardware:                     # what env=hardware2025 uses for this robot (the authors' ICRA 2025 hardware controller)
  plant: design_C.1/model_1.0 # the hardware-stage plant: motor inertia, damping, Coulomb friction
  max_velocity: 25.0          # velocity scaling v_max [rad/s] of the hardware controller (pendubot 25)
  passive_torque_limit: 0.5   # the passive elbow's motor gets up to 0.5 N m: torque limits [6, 0.5]
