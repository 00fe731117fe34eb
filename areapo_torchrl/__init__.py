"""AR-EAPO (Average-Reward Entropy Advantage Policy Optimisation) as TorchRL components.

Subpackages: ``envs`` (batched RealAIGym double pendulum), ``transforms`` (observation, reset, truncation and
reward transforms), ``objectives`` (``AREntropyGAE``, ``AREAPOLoss``), ``modules`` (networks), ``evaluation``
(the ICRA 2025 AI Olympics protocol).
"""

__version__ = "0.1.0"
