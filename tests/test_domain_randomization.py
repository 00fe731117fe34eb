"""Domain randomisation: per-env plants (PlantRandomization), ObservationNoise, ActionDelay, and their config."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from tensordict import TensorDict
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from areapo_torchrl.envs import PLANT_VECTOR_FIELDS, DoublePendulumEnv, PlantParams, make_training_env
from areapo_torchrl.training.builders import make_env
from areapo_torchrl.training.config_validation import ConfigError, validate_config
from areapo_torchrl.transforms import (
    RANDOMIZATION_PRESETS,
    ActionDelay,
    ObservationNoise,
    PlantRandomization,
    resolve_randomization,
)

CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"
MODEL_1_0 = PlantParams.from_preset("design_C.1/model_1.0")
RANGES = {"m": (0.8, 1.2), "cf": (0.5, 2.0), "torque_gain": (0.9, 1.1)}


def compose_config(overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return compose("train", overrides=["recipe=none", *overrides])  # the groups, not the one-run recipe


def _dr_env(n: int = 64, seed: int = 0, **kwargs) -> TransformedEnv:
    return make_training_env(
        "acrobot", n, plant="design_C.1/model_1.0", passive_torque_limit=0.5, randomization=RANGES, seed=seed,
        **kwargs,
    )  # fmt: skip


def _columns(names: tuple[str, ...]) -> list[int]:
    return [PLANT_VECTOR_FIELDS.index(n) for n in names]


# ----------------------------------------------------------------------------------------- plant parameters
def test_parameters_are_drawn_per_env_within_their_ranges():
    params = _dr_env().reset()["plant_params"]
    assert params.dtype == torch.float32  # stored in the env's dtype
    nominal = torch.tensor(MODEL_1_0.as_batch_vector(), dtype=torch.float32)
    factor = params / nominal
    for name, (lo, hi) in RANGES.items():
        cols = _columns({"m": ("m1", "m2"), "cf": ("cf1", "cf2"), "torque_gain": ("torque_gain",)}[name])
        f = factor[:, cols]
        assert bool((f >= lo).all() and (f <= hi).all()), name
        assert f.std() > 0.1 * (hi - lo)  # drawn per env (and per joint), not one draw for all
    assert not torch.equal(factor[:, _columns(("m1",))], factor[:, _columns(("m2",))])
    fixed = _columns(("l1", "l2", "r1", "r2", "I1", "I2", "Ir", "gr", "b1", "b2", "g"))
    assert torch.equal(params[:, fixed], nominal[fixed].expand(64, -1))


def test_parameters_are_reseeded_by_env_set_seed():
    env = _dr_env(8)
    env.set_seed(5)
    first = env.reset()["plant_params"]
    env.set_seed(5)
    assert torch.equal(env.reset()["plant_params"], first)
    assert not torch.equal(env.reset()["plant_params"], first)  # a new draw at every reset
    env.set_seed(6)
    assert not torch.equal(env.reset()["plant_params"], first)
    assert torch.equal(_dr_env(8, seed=5).reset()["plant_params"], first)


def test_partial_reset_redraws_only_the_reset_rows_and_the_env_steps_each_row_with_its_plant():
    env = _dr_env(4, p_trunc=0.0)
    td = env.reset()
    before = td["plant_params"].clone()
    td = env.step(td.set("action", torch.zeros(4, 2)))
    td = env.step_mdp(td)
    assert torch.equal(td["plant_params"], before)  # carried from step to step
    td.set("_reset", torch.tensor([[True], [False], [True], [False]]))
    after = env.reset(td)["plant_params"]
    assert torch.equal(after[[1, 3]], before[[1, 3]])
    assert not torch.equal(after[[0, 2]], before[[0, 2]])
    # each env of the batch steps as a fixed-plant env with its own parameters
    from areapo_torchrl.envs.dynamics import PlantBatch

    state, action = torch.randn(4, 4), torch.rand(4, 2) * 2 - 1
    batched = DoublePendulumEnv("acrobot", MODEL_1_0, dt=0.01, batch_size=(4,), passive_torque_limit=0.5,
                                per_env_params=True)  # fmt: skip
    out = batched.step(
        batched.reset(TensorDict({"state": state, "plant_params": after}, [4]), set_state=True).set("action", action)
    )["next", "state"]
    for i in range(4):
        single = DoublePendulumEnv("acrobot", PlantBatch(after).params(i), dt=0.01, batch_size=(1,),
                                   passive_torque_limit=0.5)  # fmt: skip
        td_i = single.reset(TensorDict({"state": state[i : i + 1]}, [1]), set_state=True)
        assert torch.equal(single.step(td_i.set("action", action[i : i + 1]))["next", "state"][0], out[i])


def test_per_env_parameters_at_the_nominal_plant_step_as_the_fixed_plant():
    # float64 env: its per-env parameters hold the nominal numbers exactly (a float32 env rounds them to float32)
    kw = {"dt": 0.01, "batch_size": (16,), "passive_torque_limit": 0.5, "seed": 0, "dtype": torch.float64}
    fixed, per_env = DoublePendulumEnv("pendubot", MODEL_1_0, **kw), DoublePendulumEnv(
        "pendubot", MODEL_1_0, per_env_params=True, **kw
    )
    state = torch.randn(16, 4, dtype=torch.float64) * 2
    action = torch.rand(16, 2, dtype=torch.float64) * 2 - 1
    outs = [
        env.step(env.reset(TensorDict({"state": state}, [16]), set_state=True).set("action", action))["next", "state"]
        for env in (fixed, per_env)
    ]
    assert torch.equal(*outs)


def test_check_env_specs_with_every_randomisation():
    env = _dr_env(4, observation_noise=(0.01, 0.1), action_delay=2, substeps=5, velocity_limit=20.0)
    check_env_specs(env)
    assert env.action_spec.shape == (4, 2)


# ------------------------------------------------------------------------------------------------ delay
def test_action_delay_first_steps():
    env = TransformedEnv(DoublePendulumEnv("acrobot", batch_size=(3,), seed=0), ActionDelay(2))
    td = env.reset()
    assert torch.equal(td["action_history"], torch.zeros(3, 2, 1))
    td.set("action_delay", torch.tensor([[0], [1], [2]]))  # one env per delay
    applied = []
    for t in range(4):
        td.set("action", torch.full((3, 1), 0.1 * (t + 1)))
        td = env.step(td)
        applied.append(td["next", "applied_torque"][:, 1] / 6.0)  # acrobot: joint 2, 6 N m per unit action
        assert torch.equal(td["action"], torch.full((3, 1), 0.1 * (t + 1)))  # the data keeps the policy's action
        td = env.step_mdp(td)
    applied = torch.stack(applied, 1)  # [env, t]
    expected = torch.tensor([[0.1, 0.2, 0.3, 0.4], [0.0, 0.1, 0.2, 0.3], [0.0, 0.0, 0.1, 0.2]])
    assert torch.allclose(applied, expected, atol=1e-6)


def test_action_delay_is_drawn_per_env_in_range_and_reseeded():
    env = TransformedEnv(DoublePendulumEnv("acrobot", batch_size=(256,), seed=0), ActionDelay(3))
    env.set_seed(1)
    delay = env.reset()["action_delay"]
    assert set(delay.unique().tolist()) == {0, 1, 2, 3}
    env.set_seed(1)
    assert torch.equal(env.reset()["action_delay"], delay)


# -------------------------------------------------------------------------------------------- obs noise
def test_observation_noise_leaves_the_true_state_and_reaches_the_observation():
    kw = {"p_trunc": 0.0, "normalize_observations": False, "encoding": "trig", "seed": 3}
    clean = make_training_env("acrobot", 512, **kw)
    noisy = make_training_env("acrobot", 512, observation_noise=(0.01, 0.5), **kw)
    td_clean, td_noisy = clean.reset(), noisy.reset()
    assert torch.equal(td_clean["state"], td_noisy["state"])  # same reset draw: the noise has its own key
    error = td_noisy["measured_state"] - td_noisy["state"]
    assert error[:, :2].std().item() == pytest.approx(0.01, rel=0.1)
    assert error[:, 2:].std().item() == pytest.approx(0.5, rel=0.1)
    assert not torch.equal(td_clean["observation"], td_noisy["observation"])
    td = noisy.step(td_noisy.set("action", torch.zeros(512, 1)))["next"]
    assert not torch.equal(td["measured_state"], td["state"])


# -------------------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "ranges, match",
    [
        ({"m": (1.2, 0.8)}, r"m: must be a factor range \[low, high\] with 0 < low <= high"),
        ({"m": (0.0, 1.2)}, r"m: must be .* 0 < low"),
        ({"I": (-1.0, 1.0)}, r"I: must be .* 0 < low"),
        ({"r": (0.0, 1.0)}, r"r: must be .* 0 < low"),
        ({"cf": (-0.5, 2.0)}, r"cf: must be .* 0 <= low"),
        ({"b": (1.0, float("inf"))}, r"b: must be"),
        ({"l": (0.9, 1.1)}, "unknown randomised field 'l'"),
        ({"m": (0.8,)}, r"m: must be a factor range"),
    ],
)
def test_bad_ranges_name_the_field_and_what_is_allowed(ranges, match):
    with pytest.raises(ValueError, match=match):
        PlantRandomization(MODEL_1_0, ranges)


def test_bad_presets_delays_and_noise():
    with pytest.raises(ValueError, match="unknown preset 'nope'; allowed: \\['robustness_2025'\\]"):
        resolve_randomization("nope")
    with pytest.raises(ValueError, match="max_delay must be an integer >= 1"):
        ActionDelay(0)
    with pytest.raises(ValueError, match="action_delay must be an integer >= 0"):
        make_training_env("acrobot", 2, action_delay=-1)
    with pytest.raises(ValueError, match="angle_std must be >= 0"):
        ObservationNoise(-0.1, 0.0)
    with pytest.raises(KeyError, match="per_env_params=True"):
        TransformedEnv(DoublePendulumEnv("acrobot", batch_size=(2,)), PlantRandomization(MODEL_1_0, RANGES)).reset()
    assert resolve_randomization("robustness_2025", {"cf": (0.25, 4.0), "m": None})["m"] == (0.8, 1.2)
    assert resolve_randomization("robustness_2025", {"cf": (0.25, 4.0)})["cf"] == (0.25, 4.0)


@pytest.mark.parametrize(
    "override, message",
    [
        ("env.randomization.preset=nope", "env.randomization.preset: must be null or one of ['robustness_2025']"),
        ("env.randomization.m=[1.2,0.8]", "env.randomization.m: must be a factor range [low, high] with 0 < low"),
        ("env.randomization.I=[0,1]", "env.randomization.I: must be a factor range"),
        ("env.randomization.cf=[-1,2]", "env.randomization.cf: must be a factor range [low, high] with 0 <= low"),
        ("env.action_delay=-1", "env.action_delay: must be an integer >= 0"),
        ("env.observation_noise.velocity_std=-1", "env.observation_noise.velocity_std: must be a finite number >= 0"),
    ],
)
def test_config_validation_names_the_field(override, message):
    with pytest.raises(ConfigError) as error:
        validate_config(compose_config(["env=hardware2025", override]))
    assert message in str(error.value)


def test_config_builds_the_randomised_env():
    cfg = validate_config(
        compose_config(
            ["env=hardware2025", "robot=pendubot", "env.randomization.preset=robustness_2025", "env.action_delay=2"]
        )
    )
    env = make_env(cfg, num_envs=4)
    names = [type(t).__name__ for t in env.transform]
    assert names[:3] == ["PlantRandomization", "ActionDelay", "GaussianReset"]
    assert env.transform[0].ranges == RANDOMIZATION_PRESETS["robustness_2025"]
    check_env_specs(env)


# ----------------------------------------------------------------------------------------- randomisation scale
def _factors(env: TransformedEnv) -> torch.Tensor:
    nominal = torch.tensor(MODEL_1_0.as_batch_vector(), dtype=torch.float64)
    return env.reset()["plant_params"] / nominal


def test_scale_shrinks_every_range_towards_the_nominal_plant_with_the_same_draws():
    full = _factors(_dr_env(32, seed=3, dtype=torch.float64))
    assert torch.equal(_factors(_dr_env(32, seed=3, dtype=torch.float64, randomization_scale=1.0)), full)
    half = _factors(_dr_env(32, seed=3, dtype=torch.float64, randomization_scale=0.5))
    torch.testing.assert_close(half - 1, 0.5 * (full - 1), rtol=0, atol=1e-12)  # u_s = 1 + s·(u − 1), same u
    env = _dr_env(32, seed=3, dtype=torch.float64, randomization_scale=0.5)
    env.transform[0].set_scale(0.0)
    assert torch.equal(_factors(env), torch.ones_like(full))  # s = 0: the nominal plant, bit for bit
    env.transform[0].set_scale(1.0)
    assert not torch.equal(_factors(env), torch.ones_like(full))


def test_a_zero_scale_builds_no_randomisation():
    env = _dr_env(4, randomization_scale=0.0)
    assert not any(isinstance(t, PlantRandomization) for t in env.transform)
    assert "plant_params" not in env.reset().keys()


@pytest.mark.parametrize("scale", [-0.1, 1.5, float("nan"), True, "1"])
def test_bad_scales_name_the_value_and_the_range(scale):
    with pytest.raises(ValueError, match=r"randomization_scale: must be a number in \[0, 1\]"):
        _dr_env(4, randomization_scale=scale)
    transform = PlantRandomization(MODEL_1_0, RANGES)
    with pytest.raises(ValueError, match=r"scale: must be a number in \[0, 1\].*got"):
        transform.set_scale(scale)
    assert transform.scale == 1.0  # a refused value changes nothing


def test_a_scale_schedule_randomises_from_its_frame_on():
    from areapo_torchrl.training.builders import make_actor_critic, make_estimator, make_loss, make_optimizer
    from areapo_torchrl.training.scheduled_values import RunSchedules

    cfg = validate_config(
        compose_config(
            [
                "env=hardware2025",
                "algo.total_frames=16384",
                "env.randomization.preset=robustness_2025",
                "env.randomization.scale={kind:steps,values:[0.0,1.0],at:[8192]}",
            ]
        )
    )
    env = make_env(cfg, num_envs=8)  # built at the schedule's largest value: with the transform
    randomization = env.transform[0]
    assert isinstance(randomization, PlantRandomization)
    actor, critic = make_actor_critic(cfg, env)
    estimator = make_estimator(cfg, critic)
    optimizer = make_optimizer(cfg, make_loss(cfg, actor, critic, estimator))
    schedules = RunSchedules.from_config(cfg)
    assert schedules.apply(0, optimizer, estimator, env)["env/randomization_scale"] == 0.0
    nominal = env.reset()["plant_params"]
    assert torch.equal(nominal, nominal[:1].expand_as(nominal))
    assert schedules.apply(8192, optimizer, estimator, env)["env/randomization_scale"] == 1.0
    assert randomization.scale == 1.0 and not torch.equal(env.reset()["plant_params"], nominal)


def test_checkpoints_without_a_scale_resume_at_scale_one():
    from areapo_torchrl.training.scheduled_values import RunSchedules

    saved = RunSchedules.from_config(validate_config(compose_config(["algo.total_frames=16384"]))).state_dict()
    del saved["env.randomization.scale"]  # a checkpoint written before the field
    assert RunSchedules.from_state_dict(saved).values(0)["env.randomization.scale"] == 1.0


def test_a_resume_may_not_switch_on_a_randomisation_that_its_run_left_out():
    from areapo_torchrl.training.scheduled_values import RunSchedules, ScheduleExtensionError

    base = ["env=hardware2025", "algo.total_frames=16384", "env.randomization.preset=robustness_2025"]
    nominal = RunSchedules.from_config(validate_config(compose_config([*base, "env.randomization.scale=0.0"])))
    later = RunSchedules.from_config(
        validate_config(compose_config([*base, "env.randomization.scale={kind:steps,values:[0.0,1.0],at:[16384]}"]))
    )
    with pytest.raises(ScheduleExtensionError, match=r"env\.randomization\.scale"):
        nominal.extended_by(later, ["env.randomization.scale"], trained_frames=8192, frames_per_batch=8192)


@pytest.mark.parametrize(
    "override, message",
    [
        ("env.randomization.scale=1.5", "env.randomization.scale: must be a number in [0, 1], got 1.5"),
        (
            "env.randomization.scale={kind:linear,start:0.0,end:-1.0}",
            "env.randomization.scale.end: must be a number in [0, 1], got -1.0",
        ),
        (
            "env.randomization.scale={kind:steps,values:[0.0,1.0],at:[8192]}",
            "env.randomization.scale: must be constant with collector=multi_sync",
        ),
    ],
)
def test_bad_scale_configs_name_the_field(override, message):
    extra = ["collector=multi_sync"] if "kind:steps" in override else []
    base = ["env=hardware2025", "algo.total_frames=16384", "env.randomization.preset=robustness_2025"]
    with pytest.raises(ConfigError) as error:
        validate_config(compose_config([*base, override, *extra]))
    assert message in str(error.value)


def test_a_scale_without_a_range_is_refused():
    with pytest.raises(ConfigError, match=r"env\.randomization\.scale: 0\.5 scales no range"):
        validate_config(compose_config(["env=hardware2025", "env.randomization.scale=0.5"]))
    validate_config(compose_config(["env=hardware2025"]))  # the default 1.0 with no range: no randomisation
