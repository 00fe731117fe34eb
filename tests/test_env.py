"""DoublePendulumEnv and the training-env factory."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from areapo_torchrl.envs import (
    DoublePendulumEnv,
    NonFiniteStateError,
    PlantParams,
    make_training_env,
    observation_normalizer,
    step,
)
from areapo_torchrl.transforms import RunningObservationNorm
from areapo_torchrl.transforms.functional import encode_observation, normalize_observation

ROBOTS = ("acrobot", "pendubot", "double_pendulum")
ICRA_PLANT = PlantParams.from_preset("design_C.1/model_1.1")


def sine_policy(td: TensorDict) -> TensorDict:
    """A deterministic state feedback in [−1, 1] (so rollouts do not touch the global RNG)."""
    state = td["state"]
    n_act = td["action"].shape[-1] if "action" in td.keys() else 1
    td["action"] = torch.sin(3 * state[..., :1] + state[..., 2:3]).expand(*state.shape[:-1], n_act).clone()
    return td


def zero_policy(td: TensorDict) -> TensorDict:
    return td.set("action", torch.zeros(*td["state"].shape[:-1], 1, dtype=td["state"].dtype))


# ---------------------------------------------------------------------------------------------- specs
@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("batch_size", [(), (3,), (2, 3)])
def test_check_env_specs_base(robot, batch_size):
    env = DoublePendulumEnv(robot, batch_size=batch_size, seed=0)
    check_env_specs(env)
    assert env.action_spec.shape == (*batch_size, 2 if robot == "double_pendulum" else 1)
    assert env.done_keys == ["done", "terminated", "truncated"]


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_check_env_specs_joint_torque_mode_and_dtype(dtype):
    env = DoublePendulumEnv("pendubot", batch_size=(4,), dtype=dtype, action_mode="joint_torque", seed=0)
    check_env_specs(env)
    assert env.action_spec.shape == (4, 2)
    assert torch.equal(env.action_spec.space.high[0], torch.tensor([6.0, 6.0], dtype=dtype))
    assert env.observation_spec["state"].dtype == dtype


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("encoding", ["realaigym", "trig"])
def test_check_env_specs_training_env(robot, encoding):
    env = make_training_env(robot, 5, encoding=encoding, max_episode_steps=50, seed=1)
    check_env_specs(env)
    assert env.observation_spec["observation"].shape == (5, 4 if encoding == "realaigym" else 6)
    assert "is_init" in env.observation_spec.keys() and "step_count" in env.observation_spec.keys()


# ----------------------------------------------------------------------------------------- dynamics
@pytest.mark.parametrize(("robot", "joints"), [("acrobot", (1,)), ("pendubot", (0,)), ("double_pendulum", (0, 1))])
def test_step_applies_limit_times_action_on_the_actuated_joint(robot, joints):
    env = DoublePendulumEnv(robot, batch_size=(6,), dtype=torch.float64, seed=0)
    gen = torch.Generator().manual_seed(0)
    state = torch.randn(6, 4, generator=gen, dtype=torch.float64)
    action = torch.rand(6, len(joints), generator=gen, dtype=torch.float64) * 2.4 - 1.2  # some beyond ±1
    td = env.step(TensorDict(state=state, action=action, batch_size=[6]))
    torque = torch.zeros(6, 2, dtype=torch.float64)
    for i, j in enumerate(joints):
        torque[:, j] = (6.0 * action[:, i]).clamp(-6, 6)
    assert torch.equal(td["next", "applied_torque"], torque)
    assert torch.equal(td["next", "state"], step(state, torque, ICRA_PLANT, 0.002))
    assert not td["next", "terminated"].any() and not td["next", "done"].any()


def test_joint_torque_mode_drives_both_joints():
    env = DoublePendulumEnv("acrobot", batch_size=(2,), dtype=torch.float64, action_mode="joint_torque", dt=0.01)
    state = torch.tensor([[0.5, -0.3, 1.0, -2.0], [3.0, 0.1, 0.0, 0.0]], dtype=torch.float64)
    torque = torch.tensor([[2.0, -1.0], [9.0, -9.0]], dtype=torch.float64)
    td = env.step(TensorDict(state=state, action=torque, batch_size=[2]))
    clipped = torch.tensor([[2.0, -1.0], [6.0, -6.0]], dtype=torch.float64)
    assert torch.equal(td["next", "applied_torque"], clipped)
    assert torch.equal(td["next", "state"], step(state, clipped, ICRA_PLANT, 0.01))


def test_env_matches_reference_rollout(reference_dir):
    """500 env steps in joint-torque mode reproduce the official RK4 rollouts (float64, 1e-10)."""
    with np.load(reference_dir / "plant_vectors.npz") as data:
        x0, u, x_ref = (torch.as_tensor(data[f"model_1.0/rollout_{k}"]) for k in ("x0", "u", "x"))
    env = DoublePendulumEnv(
        "double_pendulum",
        "design_C.1/model_1.0",
        batch_size=(8,),
        dtype=torch.float64,
        action_mode="joint_torque",
    )
    td = env.reset(TensorDict(state=x0, batch_size=[8]), set_state=True)
    for k in range(u.shape[1]):
        td["action"] = u[:, k]
        td = env.step(td)["next"]
        err = ((td["state"] - x_ref[:, k + 1]).abs().amax(-1) / x_ref[:, k + 1].abs().amax(-1)).max()
        assert err <= 1e-10, k


def test_compiled_dynamics_path_matches_eager():
    runs = {}
    for compiled in (False, True):
        env = make_training_env("pendubot", 4, dtype=torch.float64, compile_dynamics=compiled, seed=2)
        runs[compiled] = _run(env, 5)
    torch.testing.assert_close(runs[True]["next", "state"], runs[False]["next", "state"], rtol=1e-12, atol=1e-12)
    assert torch.equal(runs[True]["next", "applied_torque"], runs[False]["next", "applied_torque"])


def test_state_stays_raw_and_unwrapped():
    env = DoublePendulumEnv("acrobot", batch_size=(1,), dt=0.01, seed=0)
    td = env.reset(TensorDict(state=torch.tensor([[0.0, 0.0, 25.0, 0.0]]), batch_size=[1]), set_state=True)
    td = env.rollout(40, zero_policy, tensordict=td, auto_reset=False)
    assert td["next", "state"][..., 0].max() > 2 * math.pi  # a full turn: no wrapping


def test_terminated_is_never_set_and_reward_is_zero_without_the_reward_transform():
    env = DoublePendulumEnv("pendubot", batch_size=(16,), seed=0)
    td = env.rollout(20, sine_policy)
    assert not td["next", "terminated"].any() and not td["next", "truncated"].any()
    assert torch.count_nonzero(td["next", "reward"]) == 0


def test_reset_returns_the_initial_state_and_set_state():
    env = DoublePendulumEnv("acrobot", batch_size=(2,), initial_state=(0.1, 0.2, 0.3, 0.4))
    assert torch.equal(env.reset()["state"], torch.tensor([[0.1, 0.2, 0.3, 0.4]] * 2))
    given = torch.tensor([[1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0]])
    assert torch.equal(env.reset(TensorDict(state=given, batch_size=[2]), set_state=True)["state"], given)
    # without set_state a state in the tensordict is ignored
    assert torch.equal(
        env.reset(TensorDict(state=given, batch_size=[2]))["state"][0], torch.tensor([0.1, 0.2, 0.3, 0.4])
    )


def test_partial_reset_changes_only_the_flagged_rows():
    env = make_training_env("acrobot", 4, seed=0)
    td = env.reset()
    before = td["state"].clone()
    td["_reset"] = torch.tensor([[True], [False], [True], [False]])
    after = env.reset(td)["state"]
    assert torch.equal(after[1], before[1]) and torch.equal(after[3], before[3])
    assert not torch.equal(after[0], before[0]) and not torch.equal(after[2], before[2])


def test_partial_reset_observations_of_the_reset_rows_only():
    # the observation transforms compute the reset rows only; the others must keep their running values
    env = make_training_env("acrobot", (2, 3), seed=1, dtype=torch.float64)
    norm = observation_normalizer(env)
    td = env.rollout(3, zero_policy, break_when_any_done=False)[..., -1]["next"].exclude("reward")
    before, count = td.clone(), float(norm.count)
    reset = torch.tensor([[True, False, False], [False, False, True]]).unsqueeze(-1)
    after = env.reset(td.set("_reset", reset))
    keep = ~reset.squeeze(-1)
    for key in ("state", "observation", "applied_torque", "is_init"):
        assert torch.equal(after[key][keep], before[key][keep]), key
    expected = normalize_observation(
        encode_observation(after["state"], "realaigym", 30.0), norm.mean, norm.var, 1e-8, 10.0
    )
    assert torch.equal(after["observation"][~keep], expected[~keep])
    assert float(norm.count) == count + 2 and after["is_init"][~keep].all()


# --------------------------------------------------------------------------------------- seeding
def _run(env: TransformedEnv, steps: int = 300) -> TensorDict:
    return env.rollout(steps, sine_policy, break_when_any_done=False)


def test_same_seed_same_run_and_set_seed_reseeds():
    a = _run(make_training_env("acrobot", 8, seed=3))
    b = _run(make_training_env("acrobot", 8, seed=3))
    c = _run(make_training_env("acrobot", 8, seed=4))
    assert a["next", "done"].any()  # resets and truncations both drew random numbers
    assert torch.equal(a["observation"], b["observation"]) and torch.equal(a["next", "done"], b["next", "done"])
    assert not torch.equal(a["state"][:, 0], c["state"][:, 0])
    env = make_training_env("acrobot", 8, seed=99)
    env.set_seed(3)
    d = _run(env)
    assert torch.equal(a["state"], d["state"]) and torch.equal(a["next", "done"], d["next", "done"])


# -------------------------------------------------------------------------------------- factory
@pytest.mark.parametrize("encoding", ["realaigym", "trig"])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_training_observation_equals_the_functional_pipeline(encoding, dtype):
    """Policy input = normalize_observation(encode_observation(state)) with the env's own statistics."""
    env = make_training_env("pendubot", 16, encoding=encoding, max_velocity=20.0, dtype=dtype, seed=0)
    _run(env, 50)  # gather some statistics, then freeze them
    norm = observation_normalizer(env).freeze()
    td = _run(env, 100)
    expected = normalize_observation(
        encode_observation(td["state"], encoding, 20.0),
        norm.mean,
        norm.var,
        float(norm.eps),
        float(norm.clip),
    ).to(dtype)
    assert td["observation"].dtype == dtype
    torch.testing.assert_close(td["observation"], expected, rtol=0, atol=0)
    next_expected = normalize_observation(
        encode_observation(td["next", "state"], encoding, 20.0), norm.mean, norm.var, 1e-8, 10.0
    ).to(dtype)
    torch.testing.assert_close(td["next", "observation"], next_expected, rtol=0, atol=0)


def test_training_observation_without_normalisation():
    env = make_training_env("acrobot", 4, normalize_observations=False, seed=0)
    assert observation_normalizer(env) is None
    td = _run(env, 30)
    assert torch.equal(td["observation"], encode_observation(td["state"], "realaigym", 30.0))


def test_training_env_truncates_with_the_step_limit_and_bootstraps_from_the_final_state():
    env = make_training_env("acrobot", 3, p_trunc=0.0, max_episode_steps=10, seed=0)
    td = _run(env, 25)
    done = td["next", "done"].squeeze(-1)
    assert done[:, 9].all() and done[:, 19].all() and done.sum() == 6
    assert torch.equal(td["next", "truncated"], td["next", "done"]) and not td["next", "terminated"].any()
    # the final observation is the pre-reset one; the next root observation is the reset one
    assert not torch.equal(td["next", "state"][:, 9], td["state"][:, 10])
    assert td["is_init"][:, 10].all() and not td["is_init"][:, 9].any()


def test_training_env_dt_and_reward_arguments_reach_the_transforms():
    env = make_training_env("acrobot", 2, dt=0.005, reward_q=(1, 2, 3, 4), reward_r=0.5, reward_alpha=0.1, seed=0)
    assert env.base_env.dt == 0.005
    td = _run(env, 3)
    from areapo_torchrl.transforms.functional import quadratic_cost_reward

    expected = quadratic_cost_reward(
        td["next", "state"],
        td["next", "applied_torque"],
        torch.tensor([math.pi, 0, 0, 0]),
        (1, 2, 3, 4),
        0.5,
        0.1,
    )
    torch.testing.assert_close(td["next", "reward"], expected)


def test_reset_std_presets_in_the_factory():
    env = make_training_env("acrobot", 20000, reset_std="iros2024", seed=0)
    state = env.reset()["state"]
    assert state.std(0).max() < 0.011 and state.std(0).min() > 0.009
    with pytest.raises(ValueError, match=r"unknown reset preset 'wide'"):
        make_training_env("acrobot", 2, reset_std="wide")


def test_observation_normalizer_state_dict_round_trip():
    env = make_training_env("acrobot", 8, seed=0)
    _run(env, 20)
    saved = observation_normalizer(env).state_dict()
    assert set(saved) == {"mean", "var", "count", "eps", "clip"}
    other = make_training_env("acrobot", 8, seed=5)
    observation_normalizer(other).load_state_dict(saved)
    for key, value in observation_normalizer(other).state_dict().items():
        assert torch.equal(value, saved[key])
    assert float(saved["count"]) == pytest.approx(8 + 20 * 8 + 1e-4)


def test_observation_normalizer_lookup_errors():
    with pytest.raises(TypeError, match="must be a torchrl EnvBase"):
        observation_normalizer("env")
    env = make_training_env("acrobot", 2, normalize_observations=False)
    env.append_transform(RunningObservationNorm(4))
    env.append_transform(RunningObservationNorm(4))
    with pytest.raises(ValueError, match="2 RunningObservationNorm"):
        observation_normalizer(env)


# ---------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        (dict(robot="cartpole"), ValueError, r"unknown robot 'cartpole'; allowed: \['acrobot', 'pendubot'"),
        (dict(plant="design_Z/model_9"), ValueError, r"unknown plant preset 'design_Z/model_9'"),
        (dict(plant=3), TypeError, r"plant must be a preset name"),
        (dict(dt=0.0), ValueError, r"dt must be a finite number > 0 .*got 0\.0"),
        (dict(dt=-0.01), ValueError, r"dt must be a finite number > 0"),
        (dict(integrator="rk45"), ValueError, r"unknown integrator 'rk45'; allowed: \['rk4', 'euler'\]"),
        (dict(action_mode="torque"), ValueError, r"unknown action_mode 'torque'"),
        (dict(dtype=torch.float16), TypeError, r"dtype must be one of"),
        (dict(batch_size=(0,)), ValueError, r"batch_size entries must be > 0"),
        (dict(initial_state=(0.0, 0.0)), ValueError, r"initial_state must be 4 finite numbers"),
    ],
)
def test_bad_constructor_arguments(kwargs, error, match):
    with pytest.raises(error, match=match):
        DoublePendulumEnv(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(robot="cart"), r"unknown robot 'cart'"),
        (dict(num_envs=0), r"num_envs must be a positive int"),
        (dict(p_trunc=1.0), r"p must be in \[0, 1\), got 1\.0"),
        (dict(p_trunc=-0.1), r"p must be in \[0, 1\)"),
        (dict(reset_std=-1.0), r"reset std must be >= 0"),
        (dict(reset_std=(1.0, 2.0)), r"reset std must be a number or 4 numbers"),
        (dict(max_episode_steps=0), r"max_episode_steps must be None or a positive int"),
        (dict(encoding="polar"), r"unknown angle encoding 'polar'"),
        (dict(max_velocity=0.0), r"max_velocity must be a finite number > 0"),
        (dict(dt=-1.0), r"dt must be a finite number > 0"),
        (dict(reward_q=(1.0, -1.0, 0.0, 0.0)), r"reward q_weights must be >= 0"),
        (dict(obs_norm_clip=0.0), r"clip must be a finite number > 0"),
    ],
)
def test_bad_factory_arguments(kwargs, match):
    args = dict(robot="acrobot", num_envs=2) | kwargs
    with pytest.raises(ValueError, match=match):
        make_training_env(args.pop("robot"), args.pop("num_envs"), **args)


def test_wrong_action_shape_and_device():
    env = DoublePendulumEnv("acrobot", batch_size=(3,))
    td = env.reset()
    with pytest.raises(ValueError, match=r"action must have shape \(3, 1\), got \(3, 2\)"):
        env.step(td.set("action", torch.zeros(3, 2)))
    with pytest.raises(ValueError, match=r"action is on device meta, but the env runs on cpu"):
        env.step(TensorDict(state=torch.zeros(3, 4), action=torch.zeros(3, 1, device="meta"), batch_size=[3]))
    with pytest.raises(ValueError, match=r"action must have shape \[\.\.\., 1\] for robot='acrobot'"):
        env.joint_torque(torch.zeros(3, 2))


def test_non_finite_state_is_reported_with_its_batch_indices():
    env = DoublePendulumEnv("acrobot", batch_size=(2, 3), dtype=torch.float64)
    state = torch.zeros(2, 3, 4, dtype=torch.float64)
    state[1, 2, 3] = 1e200  # q̇2² overflows in the Coriolis term
    td = env.reset(TensorDict(state=state, batch_size=[2, 3]), set_state=True)
    with pytest.raises(NonFiniteStateError, match=r"batch indices \[\(1, 2\)\] \(1 of 6\)") as info:
        env.step(td.set("action", torch.zeros(2, 3, 1, dtype=torch.float64)))
    assert info.value.indices == [(1, 2)]
    quiet = DoublePendulumEnv("acrobot", batch_size=(2, 3), dtype=torch.float64, check_finite=False)
    out = quiet.step(td.set("action", torch.zeros(2, 3, 1, dtype=torch.float64)))
    assert not torch.isfinite(out["next", "state"][1, 2]).all() and torch.isfinite(out["next", "state"][0]).all()


def test_finite_states_whose_sum_overflows_are_not_reported():
    # the step's finiteness screen is isfinite(sum of the new state); a false alarm must go unreported
    env = DoublePendulumEnv("acrobot", batch_size=(2,), dt=0.01)
    state = torch.tensor([[2e38, 0.0, 0.0, 0.0], [2e38, 0.0, 0.0, 0.0]])  # finite rows, float32 sum overflows
    td = env.reset(TensorDict(state=state, batch_size=[2]), set_state=True)
    out = env.step(td.set("action", torch.zeros(2, 1)))["next", "state"]
    assert torch.isfinite(out).all() and not torch.isfinite(out.sum())


def test_set_state_rejects_non_finite_or_missing_states():
    env = DoublePendulumEnv("acrobot", batch_size=(1,))
    with pytest.raises(ValueError, match="non-finite"):
        env.reset(TensorDict(state=torch.tensor([[math.nan, 0, 0, 0]]), batch_size=[1]), set_state=True)
    with pytest.raises(ValueError, match='needs a tensordict with a "state"'):
        env.reset(set_state=True)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_training_env_on_cuda_matches_cpu():
    cpu = _run(make_training_env("acrobot", 8, dtype=torch.float64, normalize_observations=False, p_trunc=0.0), 20)
    env = make_training_env("acrobot", 8, dtype=torch.float64, normalize_observations=False, p_trunc=0.0, device="cuda")
    env.reset()
    td = env.rollout(20, sine_policy, tensordict=env.reset().set("state", cpu["state"][:, 0].cuda()), auto_reset=False)
    torch.testing.assert_close(td["next", "state"].cpu(), cpu["next", "state"], rtol=1e-9, atol=1e-9)
