# Pendubot: torque on the shoulder (joint 1), the elbow is passive.
name: pendubot
plant: design_C.1/model_1.1   # RealAIGym plant preset of the ICRA 2025 simulation stage (spec §7.1)
