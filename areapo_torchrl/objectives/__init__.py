"""AR-EAPO objectives: the ``AREntropyGAE`` value estimator and the ``AREAPOLoss``.

The pure tensor functions (``ar_entropy_gae``, ``update_gains``, ...) live in
:mod:`areapo_torchrl.objectives.functional`; they are not re-exported here, so that the name
``areapo_torchrl.objectives.ar_entropy_gae`` stays the estimator's module.
"""

from areapo_torchrl.objectives import functional
from areapo_torchrl.objectives.ar_entropy_gae import AREntropyGAE
from areapo_torchrl.objectives.areapo_loss import AREAPOLoss
from areapo_torchrl.objectives.functional import ARAdvantages, GainUpdate, SurrogateLoss

__all__ = ["ARAdvantages", "AREAPOLoss", "AREntropyGAE", "GainUpdate", "SurrogateLoss", "functional"]
