"""SB3's ``target_kl``: stop an iteration's epochs once a minibatch's approx-KL to the sampling policy is too large.

Before each minibatch's optimiser step the loss's ``kl_approx`` (SB3's estimator, mean of (r − 1) − log r with the
ratio r = π(a|s) / π_old(a|s); docs/training.md#kl-early-stop) is compared with 1.5 · ``target_kl``. Past it the step
is not taken and the iteration's remaining minibatches and epochs are dropped, as SB3's PPO does. ``target_kl=None``
(the default of the config groups, Table I) never stops, and the run is the same run bit for bit.
"""

from __future__ import annotations

from tensordict import TensorDictBase

__all__ = ["KL_STOP_FACTOR", "KLEarlyStop"]

#: SB3's margin: the epochs stop when approx-KL > KL_STOP_FACTOR · target_kl.
KL_STOP_FACTOR = 1.5


class KLEarlyStop:
    """``exceeded(losses)`` is True when ``losses["kl_approx"] > 1.5 · target_kl``; ``target_kl=None`` is never."""

    def __init__(self, target_kl: float | None) -> None:
        if target_kl is not None and not target_kl > 0:
            raise ValueError(f"target_kl must be null or a number > 0, got {target_kl!r}")
        self.target_kl = None if target_kl is None else float(target_kl)

    @property
    def threshold(self) -> float | None:
        """The approx-KL above which the epochs stop (None: never)."""
        return None if self.target_kl is None else KL_STOP_FACTOR * self.target_kl

    def exceeded(self, losses: TensorDictBase) -> bool:
        """Whether this minibatch's approx-KL (before its step) ends the iteration's updates; syncs only when set."""
        if self.target_kl is None:
            return False
        return bool(losses.get("kl_approx") > self.threshold)
