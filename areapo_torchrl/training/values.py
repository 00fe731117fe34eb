"""Critic values of a collected batch with one forward over the distinct observations.

Within a batch, the next observation of step t is the observation of step t+1, except where the episode ended
at t (``done``: the true final observation is stored under ``("next", "observation")``, the next root is a
reset) and at the last step. So V(s_t) for all t plus V(s'_t) at those few steps give every value the
estimator needs: for 64 × 128 frames ≈ 8.3k critic rows instead of the 16.4k of evaluating roots and nexts
separately. The values are written under the estimator's keys; an ``AREntropyGAE(skip_existing=True)`` then
uses them instead of running the critic itself.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule

__all__ = ["write_critic_values"]


@torch.no_grad()
def write_critic_values(
    critic: TensorDictModule,
    data: TensorDictBase,
    *,
    observation_key: str = "observation",
    value_keys: tuple[str, ...] = ("state_value", "entropy_value"),
    done_key: str = "done",
) -> TensorDictBase:
    """Writes ``value_keys`` at the root and under ``"next"`` of a ``[*B, T]`` batch (time last), in place.

    ``critic`` maps ``observation_key`` to every key of ``value_keys`` (the two-head critic).
    """
    if data.batch_dims < 1:
        raise ValueError(f"expected a [*B, T] batch, got batch_size {tuple(data.batch_size)}")
    names = list(data.names)
    if "time" in names and names.index("time") != data.batch_dims - 1:
        raise ValueError(f"the time dimension must be the last batch dimension, got names {names}")
    obs = data.get(observation_key)
    next_obs = data.get(("next", observation_key))
    # where s'_t is not s_{t+1}: episode ends and the last step
    distinct = data.get(("next", done_key)).reshape(data.batch_size).clone()
    distinct[..., -1] = True
    rows = torch.cat([obs.reshape(-1, obs.shape[-1]), next_obs[distinct]])
    out = critic(TensorDict({observation_key: rows}, batch_size=[rows.shape[0]]))
    n_roots = data.numel()
    for key in value_keys:
        values = out.get(key)
        root = values[:n_roots].reshape(*data.batch_size, *values.shape[1:])
        following = torch.empty_like(root)
        following[..., :-1, :] = root[..., 1:, :]
        following[distinct] = values[n_roots:]
        data.set(key, root)
        data.set(("next", key), following)
    return data
