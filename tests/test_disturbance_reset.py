"""DisturbanceReset: training resets through the evaluation protocol's reset controller, and its config."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from torchrl.envs import Compose, TransformedEnv
from torchrl.envs.utils import check_env_specs

from areapo_torchrl.envs import DoublePendulumEnv, PlantBatch, gravity_vector, make_training_env, step
from areapo_torchrl.evaluation import PointPID, get_protocol
from areapo_torchrl.training.builders import make_env
from areapo_torchrl.training.config_validation import ConfigError, validate_config
from areapo_torchrl.training.scheduled_values import RunSchedules
from areapo_torchrl.transforms import (
    BernoulliTruncation,
    DisturbanceReset,
    GaussianReset,
    PlantRandomization,
    ResetPush,
    disturbance_burst,
)

CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"
SIM = get_protocol("sim_2025")
PLANT = SIM.plant_params()


def compose_config(overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return compose("train", overrides=["recipe=none", *overrides])  # the groups, not the one-run recipe


def _env(n: int, probability: float, seed: int = 0) -> TransformedEnv:
    base = DoublePendulumEnv("acrobot", dt=0.01, batch_size=[n], dtype=torch.float64)
    reset = DisturbanceReset(base.plant, 0.01, SIM.reset_push(), probability, seed=seed)
    return TransformedEnv(base, Compose(GaussianReset(std=0.0), reset))


def _step_then_partial_reset(env: TransformedEnv, state: torch.Tensor, reset_rows: torch.Tensor):
    """One step without torque from ``state``, then a partial reset of ``reset_rows``: (reached state, reset td)."""
    td = env.reset().set("state", state)
    td.set("action", torch.zeros(*env.batch_size, 1, dtype=state.dtype))
    reached = env.step(td)["next"].clone()
    return reached["state"], env.reset(reached.clone().set("_reset", reset_rows.unsqueeze(-1)))


def _states(n: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    q = torch.tensor([math.pi, 0.0], dtype=torch.float64) + 0.3 * torch.randn(n, 2, generator=g, dtype=torch.float64)
    return torch.cat((q, torch.randn(n, 2, generator=g, dtype=torch.float64)), -1)


def _targets(n: int, seed: int = 1) -> torch.Tensor:
    return (torch.rand(n, 2, generator=torch.Generator().manual_seed(seed), dtype=torch.float64) * 2 - 1) * math.pi


# ------------------------------------------------------------------------------------------------ the burst
def test_the_burst_is_the_evaluation_pid_with_gravity_compensation_step_by_step():
    x0, target = _states(16), _targets(16)
    gains, n = SIM.reset_push().at(0.01)
    assert n == 20 and gains.dt == pytest.approx(0.005)  # 0.001 s called every 0.002 s → 0.005 s every 0.01 s
    pid = PointPID(gains, 16, dtype=torch.float64)  # the evaluation's stateful PID, with a fresh history
    pid.set_goal(torch.arange(16), target)
    x = x0
    for _ in range(n):
        x = step(x, pid(x[:, :2]) - gravity_vector(x[:, :2], PLANT), PLANT, 0.01)
    torch.testing.assert_close(disturbance_burst(x0, target, PLANT, PLANT, gains, 0.01, n), x, rtol=0, atol=0)


def test_gravity_compensation_holds_a_pose_at_its_target():
    q = torch.tensor([[1.0, 0.5], [-2.0, 1.5]], dtype=torch.float64)
    x0 = torch.cat((q, torch.zeros(2, 2, dtype=torch.float64)), -1)  # at rest, away from any equilibrium
    gains, n = SIM.reset_push().at(0.01)
    torch.testing.assert_close(disturbance_burst(x0, q, PLANT, PLANT, gains, 0.01, n), x0, rtol=0, atol=1e-9)
    # without the compensation (a zero-gravity model of the plant compensating) it falls
    weightless = dataclasses.replace(PLANT, g=0.0)
    fallen = disturbance_burst(x0, q, PLANT, weightless, gains, 0.01, n)
    assert (fallen - x0).abs().max() > 0.05


def test_scaling_the_pid_dt_keeps_the_burst_of_the_protocol_step():
    """The same 0.2 s burst at the training dt 0.01 s and at the protocol's 0.002 s agree closely only with the
    PID's own dt scaled with the call interval (its derivative gain per second kept)."""
    x0, target = _states(64), _targets(64)
    push = SIM.reset_push()
    (fine_gains, fine_n), (gains, n) = push.at(0.002), push.at(0.01)
    assert fine_gains == push.gains and fine_n == 100  # at the protocol's own step: its PID as it is
    fine = disturbance_burst(x0, target, PLANT, PLANT, fine_gains, 0.002, fine_n)
    coarse = disturbance_burst(x0, target, PLANT, PLANT, gains, 0.01, n)
    unscaled = disturbance_burst(x0, target, PLANT, PLANT, push.gains, 0.01, n)  # D 5x too weak
    error, error_unscaled = (coarse - fine).abs().median(0).values, (unscaled - fine).abs().median(0).values
    assert (error[:2] < 0.03).all() and (error[2:] < 1.0).all()
    assert (error_unscaled > 3 * error).all()


# ------------------------------------------------------------------------------------------------ the transform
def test_partial_resets_start_from_the_pushed_last_state_of_the_reset_rows_only():
    env, state = _env(6, 1.0, seed=5), _states(6)
    rows = torch.tensor([True, False, True, True, False, True])
    reached, reset = _step_then_partial_reset(env, state, rows)
    g = torch.Generator().manual_seed(5)  # the transform's draws: a coin per reset row, then its target
    coin, target = torch.rand(4, generator=g, dtype=torch.float64), torch.rand(4, 2, generator=g, dtype=torch.float64)
    assert (coin < 1).all()
    gains, n = SIM.reset_push().at(0.01)
    expected = disturbance_burst(reached[rows], (2 * target - 1) * math.pi, PLANT, PLANT, gains, 0.01, n)
    torch.testing.assert_close(reset["state"][rows], expected, rtol=0, atol=0)
    torch.testing.assert_close(reset["state"][~rows], reached[~rows], rtol=0, atol=0)  # not reset: as reached


def test_probability_draws_per_reset_and_zero_is_the_env_without_the_transform():
    env, state = _env(2000, 0.3, seed=0), _states(2000)
    _, reset = _step_then_partial_reset(env, state, torch.ones(2000, dtype=torch.bool))
    pushed = reset["state"].abs().sum(-1) > 0  # the fresh draw (σ = 0) is exactly hanging at rest
    assert 0.26 < pushed.double().mean() < 0.34

    def rollout(*extra) -> torch.Tensor:  # resets and truncations drawn from the base env's generator
        base = DoublePendulumEnv("acrobot", dt=0.01, batch_size=[8], dtype=torch.float64, seed=3)
        env = TransformedEnv(base, Compose(GaussianReset(std=1.0), *extra, BernoulliTruncation(0.2)))
        torch.manual_seed(0)  # the random actions
        return env.rollout(50, break_when_any_done=False)["state"]

    without = rollout()
    assert torch.equal(rollout(DisturbanceReset(PLANT, 0.01, SIM.reset_push(), 0.0)), without)  # draws nothing
    assert not torch.equal(rollout(DisturbanceReset(PLANT, 0.01, SIM.reset_push(), 1.0)), without)


def test_a_full_reset_and_the_first_reset_start_afresh():
    env = _env(4, 1.0)
    assert env.reset()["state"].abs().max() == 0  # nothing stepped yet
    td = env.reset().set("action", torch.zeros(4, 1, dtype=torch.float64))
    env.step(td.set("state", _states(4)))
    assert env.reset()["state"].abs().max() == 0  # a full reset (no "_reset") is no disturbance


def test_training_env_rollouts_continue_truncated_episodes_through_a_push():
    env = make_training_env(
        "acrobot", 16, reset_std=0.0, p_trunc=0.2, disturbance_reset=1.0, disturbance_push=SIM.reset_push(), seed=0
    )
    check_env_specs(env)
    r = env.rollout(30, break_when_any_done=False)
    ended = r["next", "truncated"].squeeze(-1)[:, :-1]
    starts, last = r["state"][:, 1:][ended], r["next", "state"][:, :-1][ended]
    assert ended.sum() > 20 and (starts.abs().sum(-1) > 0).all()  # never the fresh draw (hanging at rest)
    assert (starts != last).any(-1).all()  # pushed on from where the episode ended (exactly: the test above)


def test_per_env_plants_push_with_the_ended_episode_plant():
    base = DoublePendulumEnv(
        "acrobot", "design_C.1/model_1.0", dt=0.01, substeps=5, batch_size=[4], dtype=torch.float64,
        passive_torque_limit=0.5, per_env_params=True, seed=0,
    )  # fmt: skip
    push = get_protocol("hardware_2025").reset_push()
    reset = DisturbanceReset(base.plant, 0.01, push, 1.0, substeps=5, seed=7)
    randomization = PlantRandomization(base.plant, {"m": (0.5, 2.0)})
    env = TransformedEnv(base, Compose(randomization, GaussianReset(std=0.0), reset))
    assert reset.n_steps == 100  # the hardware protocol's 1 s at 0.01 s
    td = env.reset().set("state", _states(4)).set("action", torch.zeros(4, 2, dtype=torch.float64))
    reached = env.step(td)["next"].clone()
    after = env.reset(reached.clone().set("_reset", torch.ones(4, 1, dtype=torch.bool)))
    assert not torch.equal(after["plant_params"], reached["plant_params"])  # the new episode draws a new plant

    g = torch.Generator().manual_seed(7)
    _, target = torch.rand(4, generator=g, dtype=torch.float64), torch.rand(4, 2, generator=g, dtype=torch.float64)
    target = (2 * target - 1) * math.pi
    gains, n = push.at(0.01)
    ended = PlantBatch(reached["plant_params"], base.plant.torque_limit)
    expected = disturbance_burst(reached["state"], target, ended, base.plant, gains, 0.01, n, "rk4", 5)
    torch.testing.assert_close(after["state"], expected, rtol=0, atol=0)
    nominal = disturbance_burst(reached["state"], target, base.plant, base.plant, gains, 0.01, n, "rk4", 5)
    assert (nominal - expected).abs().max() > 1e-3  # the ended plant, not the nominal one


def test_compiled_burst_equals_the_eager_burst_to_round_off():
    push = get_protocol("hardware_2025").reset_push()
    gains, _ = push.at(0.01)
    x0, target = _states(3).float(), _targets(3).float()
    per_env = PlantBatch.nominal(PLANT, (3,), dtype=torch.float32)
    per_env.values[:, :2] *= torch.tensor([[0.9], [1.0], [1.1]])  # m1, m2 per row
    for plant in (PLANT, per_env):
        eager = disturbance_burst(x0, target, plant, PLANT, gains, 0.01, 6)
        compiled = disturbance_burst(x0, target, plant, PLANT, gains, 0.01, 6, compile=True)
        torch.testing.assert_close(compiled, eager, rtol=1e-5, atol=1e-5)
        assert not torch.equal(eager, x0)  # it moved


def test_compile_dynamics_compiles_the_burst_too():
    push = get_protocol("sim_2025").reset_push()
    for compiled in (False, True):
        env = make_training_env("acrobot", 2, compile_dynamics=compiled, disturbance_reset=0.5, disturbance_push=push)
        (reset,) = (t for t in env.transform if isinstance(t, DisturbanceReset))
        assert reset.compile is compiled


def test_bad_arguments_name_the_value():
    base = DoublePendulumEnv("acrobot", dt=0.01, batch_size=[2])
    push = SIM.reset_push()
    with pytest.raises(ValueError, match=r"probability: must be a probability in \[0, 1\].*1.5"):
        DisturbanceReset(base.plant, 0.01, push, 1.5)
    with pytest.raises(TypeError, match="push must be a ResetPush"):
        DisturbanceReset(base.plant, 0.01, "sim_2025", 0.5)
    with pytest.raises(ValueError, match=r"ResetPush\.duration must be a finite number > 0"):
        ResetPush(push.gains, 0.002, 0.0)
    with pytest.raises(ValueError, match=r"disturbance_reset = 0\.5 needs disturbance_push"):
        make_training_env("acrobot", 2, disturbance_reset=0.5)
    with pytest.raises(ValueError, match="disturbance_reset: must be a probability"):
        make_training_env("acrobot", 2, disturbance_reset=-0.1)
    gains, _ = push.at(0.01)
    with pytest.raises(ValueError, match=r"target \[\.\.\., 2\] alike, got \(2, 4\) and \(3, 2\)"):
        disturbance_burst(torch.zeros(2, 4), torch.zeros(3, 2), PLANT, PLANT, gains, 0.01, 20)
    with pytest.raises(ValueError, match="n_steps must be an integer >= 0, got -1"):
        disturbance_burst(torch.zeros(2, 4), torch.zeros(2, 2), PLANT, PLANT, gains, 0.01, -1)
    with pytest.raises(ValueError, match="unknown integrator 'rk5'"):
        disturbance_burst(torch.zeros(2, 4), torch.zeros(2, 2), PLANT, PLANT, gains, 0.01, 1, "rk5")


# ------------------------------------------------------------------------------------------------ config
@pytest.mark.parametrize(
    "override, message",
    [
        ("env.disturbance_reset.probability=1.5", "env.disturbance_reset.probability: must be a probability in [0, 1]"),
        ("env.disturbance_reset.protocol=nope", "env.disturbance_reset.protocol: must be one of ['hardware_2025',"),
    ],
)
def test_config_validation_names_the_field(override, message):
    with pytest.raises(ConfigError) as error:
        validate_config(compose_config([override]))
    assert message in str(error.value)


def test_config_builds_the_push_of_its_protocol_and_schedules_the_probability():
    cfg = validate_config(
        compose_config(
            [
                "env.disturbance_reset.protocol=hardware_2025",
                "algo.total_frames=1000000",
                "env.disturbance_reset.probability={kind: steps, values: [0.0, 0.5], at: [500000]}",
            ]
        )
    )
    env = make_env(cfg, num_envs=4)
    transform = next(t for t in env.transform if isinstance(t, DisturbanceReset))
    assert transform.push == get_protocol("hardware_2025").reset_push() and transform.probability == 0.5
    schedules = RunSchedules.from_config(cfg)
    assert schedules.values(0)["env.disturbance_reset.probability"] == 0.0
    assert schedules.values(600_000)["env.disturbance_reset.probability"] == 0.5
    default = make_env(validate_config(compose_config([])), num_envs=4)
    assert not any(isinstance(t, DisturbanceReset) for t in default.transform)  # off by default
