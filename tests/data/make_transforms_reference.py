"""Record the reference rollouts of ``tests/test_transforms_reference.py`` (``transforms_reference.pt``).

Run it with the code whose behaviour is the reference (it uses only the public ``make_training_env``):

    python tests/data/make_transforms_reference.py tests/data/transforms_reference.pt

Each scenario is a fixed-seed rollout of ``make_training_env(robot, 8, **options)`` with actions drawn from a
seeded generator, ``STEPS`` steps without stopping at episode ends (so partial resets happen), and records its
``"next"`` entries (observations, rewards, done flags, raw states) and the root observations, states,
actions and ``is_init`` flags (the reset data), plus the running normaliser's statistics at the end.
"""

from __future__ import annotations

import sys

import torch

BATCH, STEPS = 8, 200

#: name -> make_training_env options (all transforms, both encodings, every robot, a torque cost, float64)
SCENARIOS: dict[str, dict] = {
    "acrobot_realaigym": {"robot": "acrobot", "encoding": "realaigym"},
    "acrobot_trig": {"robot": "acrobot", "encoding": "trig", "uptime_bonus": 0.5},
    "pendubot_realaigym": {"robot": "pendubot", "encoding": "realaigym", "uptime_bonus": 1.0, "p_trunc": 0.02},
    "pendubot_trig": {"robot": "pendubot", "encoding": "trig", "max_episode_steps": 50},
    "double_pendulum_trig_iros": {
        "robot": "double_pendulum",
        "encoding": "trig",
        "reward_q": (50.0, 50.0, 4.0, 2.0),
        "reward_r": 1.0,
        "reset_std": 0.5,
        "max_velocity": 20.0,
    },
    "acrobot_realaigym_f64": {"robot": "acrobot", "encoding": "realaigym", "dtype": torch.float64, "p_trunc": 0.05},
    "acrobot_unnormalized": {"robot": "acrobot", "encoding": "realaigym", "normalize_observations": False},
}

ROOT_KEYS = ("observation", "state", "action", "is_init")


def rollout(options: dict, steps: int = STEPS) -> dict[str, torch.Tensor]:
    """The recorded entries of one scenario's rollout (see the module docstring)."""
    from areapo_torchrl.envs import make_training_env, observation_normalizer

    options = dict(options)
    robot = options.pop("robot")
    env = make_training_env(robot, BATCH, seed=0, **options)
    gen = torch.Generator().manual_seed(1)
    spec = env.action_spec

    def policy(td):
        u = torch.rand(spec.shape, generator=gen, dtype=torch.float64) * 2.2 - 1.1  # some beyond ±1: clipped
        return td.set("action", u.to(spec.dtype))

    data = env.rollout(steps, policy, break_when_any_done=False)
    # every "next" entry, and the root entries that are not a copy of the previous step's "next" (resets)
    data = data.select("next", *ROOT_KEYS)
    out = {key: value.clone() for key, value in data.flatten_keys("/").items()}  # "next/reward", ...
    norm = observation_normalizer(env)
    if norm is not None:
        for name, value in norm.export_statistics().items():
            out[f"norm_{name}"] = torch.as_tensor(value)
    return out


def main(path: str) -> None:
    torch.set_num_threads(1)
    torch.save({name: rollout(options) for name, options in SCENARIOS.items()}, path)


if __name__ == "__main__":
    main(sys.argv[1])
