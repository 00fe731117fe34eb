"""One optimiser step of the recipe: backward, global grad-norm clip, and a skip when the gradient is not finite."""

from __future__ import annotations

import logging
from collections.abc import Iterable

import torch

__all__ = ["gradient_step"]

log = logging.getLogger(__name__)


def gradient_step(
    loss: torch.Tensor,
    optimizer: torch.optim.Optimizer,
    parameters: Iterable[torch.nn.Parameter],
    max_grad_norm: float,
    frozen: Iterable[torch.nn.Parameter] = (),
) -> bool:
    """``loss.backward()``, clip the global grad norm to ``max_grad_norm``, ``optimizer.step()``; True if stepped.

    A non-finite loss or gradient norm skips the step (returns False) and leaves the weights and the optimiser's
    moments as they were: a single NaN gradient would otherwise reach every weight through the clip's scale and
    Adam's moments, and the next rollout would stop the run with NaN actions.

    ``frozen`` parameters lose their gradients before the clip: Adam leaves them and their moments as they are
    (the recipe's critic warm-up), and the clip's norm is over the others.
    """
    parameters = list(parameters)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    for parameter in frozen:
        parameter.grad = None
    grad_norm = torch.nn.utils.clip_grad_norm_(parameters, max_grad_norm)
    if not bool(torch.isfinite(grad_norm) & torch.isfinite(loss.detach())):
        optimizer.zero_grad(set_to_none=True)
        log.warning("skipped an optimiser step: loss %s, gradient norm %s", loss.item(), grad_norm.item())
        return False
    optimizer.step()
    return True
