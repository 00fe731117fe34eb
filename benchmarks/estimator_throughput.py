"""Throughput of ``AREntropyGAE`` against torchrl's ``GAE`` on the same collected-like batches.

Both estimators run as modules on a ``[N, T]`` tensordict whose values are already present (``value_network=None``),
so the figure is the estimator itself: AR-EAPO does two GAEs (reward and entropy streams) plus the entropy
reward and the gain centring; torchrl's ``GAE`` (default settings: the loop kernel) does one. ``--with-critic``
adds a run where both call the report's 4→512→512 critic (one two-head call for AR-EAPO, one head for GAE):
``areapo_ms`` is ``AREntropyGAE(shifted=True)`` (the critic over the distinct observations only, as the training
recipe runs it), ``gae_ms`` torchrl's default ``GAE`` (root and next stacked), plus ``areapo_unshifted_ms`` and
``gae_shifted_ms`` (torchrl's budgeted ``shifted=True``, which masks samples displaced by resets).

Prints one line per case and, last, a JSON line with ``areapo_ms``, ``gae_ms`` and ``ratio`` (medians, for the
largest batch) plus every case.

    python benchmarks/estimator_throughput.py [--repeats 21] [--threads 1] [--device cpu] [--with-critic]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.objectives.value import GAE

from areapo_torchrl.modules import CriticNetwork, make_critic
from areapo_torchrl.objectives import AREntropyGAE

SIZES = ((64, 128), (4096, 128))
OBS_DIM = 4


def make_batch(num_envs: int, num_steps: int, device: torch.device, with_values: bool) -> TensorDict:
    gen = torch.Generator().manual_seed(0)
    shape = (num_envs, num_steps)

    def randn(*tail: int) -> torch.Tensor:
        return torch.randn(*shape, *tail, generator=gen)

    truncated = torch.rand(*shape, 1, generator=gen) < 0.005
    obs, final_obs = randn(OBS_DIM), randn(OBS_DIM)
    # collector layout: the next observation is the next root unless truncated (or at the last step)
    next_obs = torch.where(truncated, final_obs, torch.cat((obs[:, 1:], final_obs[:, -1:]), 1))
    data = {
        "observation": obs,
        "action_log_prob": randn(),
        "next": {
            "observation": next_obs,
            "reward": randn(1),
            "done": truncated.clone(),
            "terminated": torch.zeros_like(truncated),
        },
    }
    if with_values:
        for key in ("state_value", "entropy_value"):
            data[key] = randn(1)
            data["next"][key] = randn(1)
    td = TensorDict(data, batch_size=shape).to(device)
    td.refine_names(None, "time")
    return td


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize()


def median_ms(fn: Callable[[], object], repeats: int, device: torch.device, warmup: int = 3) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        sync(device)
        start = time.perf_counter()
        fn()
        sync(device)
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times)


class ValueHead(nn.Module):
    def __init__(self, critic: CriticNetwork) -> None:
        super().__init__()
        self.critic = critic

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.critic(obs)[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=21)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--with-critic", action="store_true", help="also time both with the 512x512 critic")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    device = torch.device(args.device)

    areapo = AREntropyGAE(value_network=None, device=device)
    gae = GAE(gamma=1.0, lmbda=0.8, value_network=None, device=device)
    gae_vec = GAE(gamma=1.0, lmbda=0.8, value_network=None, vectorized=True, device=device)
    cases = {}
    for num_envs, num_steps in SIZES:
        td = make_batch(num_envs, num_steps, device, with_values=True)
        case = {
            "areapo_ms": median_ms(lambda td=td: areapo(td.copy()), args.repeats, device),
            "gae_ms": median_ms(lambda td=td: gae(td.copy()), args.repeats, device),
            "gae_vectorized_ms": median_ms(lambda td=td: gae_vec(td.copy()), args.repeats, device),
        }
        case["ratio"] = case["areapo_ms"] / case["gae_ms"]
        cases[f"{num_envs}x{num_steps}"] = case

    if args.with_critic:
        torch.manual_seed(0)
        net = CriticNetwork(OBS_DIM).to(device)
        value_net = TensorDictModule(ValueHead(net), in_keys=["observation"], out_keys=["state_value"])
        estimators = {
            "areapo_ms": AREntropyGAE(value_network=make_critic(net), shifted=True, device=device),
            "gae_ms": GAE(gamma=1.0, lmbda=0.8, value_network=value_net, device=device),
            "areapo_unshifted_ms": AREntropyGAE(value_network=make_critic(net), device=device),
            "gae_shifted_ms": GAE(gamma=1.0, lmbda=0.8, value_network=value_net, shifted=True, device=device),
        }
        num_envs, num_steps = SIZES[0]
        td = make_batch(num_envs, num_steps, device, with_values=False)
        repeats = max(3, args.repeats // 4)
        case = {
            name: median_ms(lambda estimator=estimator: estimator(td.copy()), repeats, device, warmup=1)
            for name, estimator in estimators.items()
        }
        case["ratio"] = case["areapo_ms"] / case["gae_ms"]
        cases[f"{num_envs}x{num_steps}_with_critic"] = case

    for name, case in cases.items():
        print(f"{name:>22}: " + ", ".join(f"{k} {v:.3f}" for k, v in case.items()))
    primary = f"{SIZES[-1][0]}x{SIZES[-1][1]}"
    summary = {
        "areapo_ms": cases[primary]["areapo_ms"],
        "gae_ms": cases[primary]["gae_ms"],
        "ratio": cases[primary]["ratio"],
        "primary": primary,
        "statistic": f"median of {args.repeats}",
        "threads": args.threads,
        "device": str(device),
        "torch": torch.__version__,
        "cases": cases,
    }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
