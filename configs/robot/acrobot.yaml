# Acrobot: torque on the elbow (joint 2), the shoulder is passive.
name: acrobot
plant: design_C.1/model_1.1   # RealAIGym plant preset of the ICRA 2025 simulation stage (spec §7.1)
