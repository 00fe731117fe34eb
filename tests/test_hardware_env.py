"""The hardware-stage training env: one action per joint (passive torque limit), the VelocityLimit transform and the
env=hardware2025 preset."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from areapo_torchrl.envs import DoublePendulumEnv, PlantParams, make_training_env
from areapo_torchrl.training.builders import env_kwargs, make_actor_critic, make_env
from areapo_torchrl.training.config_validation import ConfigError, validate_config
from areapo_torchrl.training.scheduled_values import RunSchedules
from areapo_torchrl.transforms import GaussianReset, PositionLimit, VelocityLimit
from areapo_torchrl.transforms.functional import fold_angles

CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"


def compose_config(overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return compose("train", overrides=["recipe=none", *overrides])  # the groups, not the one-run recipe


# ------------------------------------------------------------------------------------ passive torque limit
@pytest.mark.parametrize("robot, limits", [("acrobot", (0.5, 6.0)), ("pendubot", (6.0, 0.5))])
def test_passive_torque_limit_gives_one_action_per_joint(robot, limits):
    env = DoublePendulumEnv(robot, "design_C.1/model_1.0", batch_size=(3,), passive_torque_limit=0.5, seed=0)
    check_env_specs(env)
    assert env.action_spec.shape == (3, 2) and env.action_joints == (0, 1)
    assert env.torque_limit == limits
    action = torch.tensor([[1.0, 1.0], [-0.5, 0.25], [0.0, -1.0]])
    assert torch.equal(env.joint_torque(action), action * torch.tensor(limits))
    td = env.reset()
    out = env.step(td.set("action", action))["next"]
    assert torch.equal(out["applied_torque"], action * torch.tensor(limits))


def test_zero_passive_torque_limit_keeps_one_action():
    env = DoublePendulumEnv("acrobot", batch_size=(2,), passive_torque_limit=0.0, seed=0)
    assert env.action_spec.shape == (2, 1) and env.torque_limit == (6.0,)
    assert torch.equal(env.joint_torque(torch.tensor([[0.5], [-1.0]])), torch.tensor([[0.0, 3.0], [0.0, -6.0]]))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"passive_torque_limit": -0.1}, "passive_torque_limit must be a finite number >= 0"),
        ({"passive_torque_limit": float("nan")}, "passive_torque_limit must be a finite number >= 0"),
        ({"passive_torque_limit": 7.0}, "<= the plant's limit on the passive joint"),
        ({"passive_torque_limit": 0.5, "action_mode": "joint_torque"}, "needs action_mode='normalized'"),
        ({"passive_torque_limit": 0.5, "robot": "double_pendulum"}, "robot 'acrobot' or 'pendubot'"),
    ],
)
def test_passive_torque_limit_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DoublePendulumEnv(**{"robot": "acrobot", **kwargs})


# --------------------------------------------------------------------------------------------- velocity limit
def _limit_env(**kwargs) -> TransformedEnv:
    """A base env whose state we set, then one VelocityLimit (reward entry added by a constant-reward stand-in)."""
    return TransformedEnv(DoublePendulumEnv("acrobot", batch_size=(3,), seed=0), VelocityLimit(20.0, **kwargs))


def _step_from(env: TransformedEnv, velocities) -> TensorDict:
    state = torch.tensor([[0.0, 0.0, *v] for v in velocities])
    td = env.reset(TensorDict({"state": state}, batch_size=[3]), set_state=True)
    return env.step(td.set("action", torch.zeros(3, 1)))["next"]


def test_velocity_limit_terminates_and_penalises_only_violating_rows():
    # free fall for one 2 ms step barely changes q̇: rows 1 (|q̇1| = 25) and 2 (q̇2 = −21) violate, row 0 (19.9) not
    out = _step_from(_limit_env(terminate=True, penalty=10.0), [(19.9, 0.0), (-25.0, 0.0), (0.0, -21.0)])
    assert out["terminated"].squeeze(-1).tolist() == [False, True, True]
    assert out["done"].squeeze(-1).tolist() == [False, True, True]
    assert not out["truncated"].any()
    assert out["reward"].squeeze(-1).tolist() == [0.0, -10.0, -10.0]


def test_velocity_limit_penalty_only_leaves_episodes_running():
    out = _step_from(_limit_env(terminate=False, penalty=2.5), [(0.0, 0.0), (30.0, 0.0), (0.0, 0.0)])
    assert not out["done"].any() and not out["terminated"].any()
    assert out["reward"].squeeze(-1).tolist() == [0.0, -2.5, 0.0]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"limit": 0.0}, "velocity limit must be a finite number > 0"),
        ({"limit": float("inf")}, "velocity limit must be a finite number > 0"),
        ({"penalty": -1.0}, "penalty must be a finite number >= 0"),
        ({"terminate": False, "penalty": 0.0}, "does nothing"),
    ],
)
def test_velocity_limit_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        VelocityLimit(**kwargs)


def test_training_env_with_velocity_limit_passes_specs_and_resets_terminated_rows():
    env = make_training_env(
        "pendubot", 16, plant="design_C.1/model_1.0", passive_torque_limit=0.5, velocity_limit=20.0,
        velocity_limit_penalty=1.0, encoding="trig", max_velocity=25.0, seed=3,
    )
    check_env_specs(env)
    assert env.action_spec.shape == (16, 2)
    # bang-bang on both joints spins the pendubot past 20 rad/s within 3 s
    policy = lambda td: td.set("action", torch.ones(16, 2))  # noqa: E731
    td = env.rollout(300, policy, break_when_any_done=False)
    terminated = td["next", "terminated"]
    assert terminated.any()
    speed = td["next", "state"][..., 2:].abs().amax(-1, keepdim=True)
    assert torch.equal(terminated, speed > 20.0)
    # the step after a termination starts a new episode (the reset state, not the violating one)
    b, t = terminated.squeeze(-1).nonzero()[0].tolist()
    if t + 1 < td.shape[1]:
        assert td["is_init"][b, t + 1]


# --------------------------------------------------------------------------------------------- position limit
def test_position_limit_terminates_and_penalises_rows_past_3_5_pi():
    env = TransformedEnv(DoublePendulumEnv("acrobot", batch_size=(3,), seed=0), PositionLimit(penalty=10.0))
    limit = 3.5 * math.pi
    state = torch.tensor([[0.0, limit - 0.01, 0.0, 0.0], [0.0, limit + 0.01, 0.0, 0.0], [-limit - 0.01, 0.0, 0.0, 0.0]])
    td = env.reset(TensorDict({"state": state}, batch_size=[3]), set_state=True)
    out = env.step(td.set("action", torch.zeros(3, 1)))["next"]
    assert out["terminated"].squeeze(-1).tolist() == [False, True, True]
    assert out["reward"].squeeze(-1).tolist() == [0.0, -10.0, -10.0]
    # the velocity limit ignores these (its speed is 0), and the position limit ignores speeds
    assert not VelocityLimit(20.0).violation(state).any()
    assert not PositionLimit().violation(torch.tensor([[0.0, 0.0, 30.0, -30.0]])).any()
    # switched off (a schedule's +∞) and on again, with another penalty: the same rows, the new penalty
    limit_transform = env.transform
    limit_transform.set_limit(math.inf)
    off = env.step(td.set("action", torch.zeros(3, 1)))["next"]
    assert not off["terminated"].any() and off["reward"].squeeze(-1).tolist() == [0.0, 0.0, 0.0]
    limit_transform.set_limit(limit)
    limit_transform.set_penalty(2.0)
    on = env.step(td.set("action", torch.zeros(3, 1)))["next"]
    assert on["reward"].squeeze(-1).tolist() == [0.0, -2.0, -2.0]
    with pytest.raises(ValueError, match=r"position limit must be a number > 0 \(rad\) or inf \(off\), got -1"):
        limit_transform.set_limit(-1.0)
    with pytest.raises(ValueError, match=r"position-limit penalty must be a finite number >= 0, got inf"):
        limit_transform.set_penalty(math.inf)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"limit": 0.0}, r"position limit must be a finite number > 0 \(rad\)"),
        ({"limit": float("nan")}, "position limit must be a finite number > 0"),
        ({"penalty": float("inf")}, "position-limit penalty must be a finite number >= 0"),
        ({"terminate": False, "penalty": 0.0}, "PositionLimit with terminate=False and penalty=0 does nothing"),
    ],
)
def test_position_limit_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PositionLimit(**kwargs)


def test_training_env_with_position_limit_starts_inside_it_and_sees_the_winding():
    limit = 3.5 * math.pi
    kwargs = dict(plant="design_C.1/model_1.0", passive_torque_limit=0.5, encoding="trig_unwrapped", seed=3)
    env = make_training_env("acrobot", 256, position_limit=limit, position_limit_penalty=10.0, **kwargs)
    reset = env.reset()
    q = reset["state"][:, :2]
    assert q.abs().max() <= limit and (q.abs() > math.pi).any()  # inside the limit, not wrapped to ±π
    # the same draw as without the limit, moved by whole turns where it was beyond it
    unlimited = make_training_env("acrobot", 256, normalize_observations=False, **kwargs).reset()["state"]
    turns = (unlimited[:, :2] - q) / (2 * math.pi)
    torch.testing.assert_close(turns, turns.round(), atol=1e-5, rtol=0)
    assert (turns != 0).any() and torch.equal(unlimited[:, 2:], reset["state"][:, 2:])
    raw = make_training_env("acrobot", 256, position_limit=limit, normalize_observations=False, **kwargs).reset()
    torch.testing.assert_close(raw["observation"][:, 4:6], raw["state"][:, :2] / limit)
    assert raw["observation"].shape == (256, 8)
    check_env_specs(env)
    # bang-bang on the elbow winds it past 3.5π: those steps, and only those, terminate
    td = env.rollout(300, lambda td: td.set("action", torch.ones(256, 2)), break_when_any_done=False)
    past = td["next", "state"][..., :2].abs().amax(-1, keepdim=True) > limit
    fast = td["next", "state"][..., 2:].abs().amax(-1, keepdim=True) > 20.0
    assert past.any() and torch.equal(td["next", "terminated"], past)
    assert (past & ~fast).any()


def test_fold_angles_moves_whole_turns_into_the_limit():
    q = torch.tensor([0.0, 10.9, -10.9, 11.1, -11.1, 25.0, -40.0, 1000.0], dtype=torch.float64)
    folded = fold_angles(q, 3.5 * math.pi)
    assert folded[:3].tolist() == q[:3].tolist()
    assert (folded.abs() <= 3.5 * math.pi).all() and (folded[3:].abs() > 3.5 * math.pi - 2 * math.pi).all()
    turns = (q - folded) / (2 * math.pi)
    torch.testing.assert_close(turns, turns.round(), atol=1e-9, rtol=0)
    with pytest.raises(ValueError, match=r"angle_limit must be None or a finite number >= π"):
        GaussianReset(angle_limit=3.0)
    for bad in (3.0, float("inf")):
        with pytest.raises(ValueError, match=rf"position_limit must be None or a finite number >= π .*got {bad}"):
            make_training_env("acrobot", 2, position_limit=bad)


# ------------------------------------------------------------------------------------------ the preset
@pytest.mark.parametrize("robot, vmax, limits", [("acrobot", 20.0, (0.5, 6.0)), ("pendubot", 25.0, (6.0, 0.5))])
def test_hardware2025_preset(robot, vmax, limits):
    cfg = validate_config(compose_config(["env=hardware2025", f"robot={robot}", "algo=hardware2025"]))
    kwargs = env_kwargs(cfg)
    assert kwargs["plant"] == "design_C.1/model_1.0" and kwargs["max_velocity"] == vmax
    assert kwargs["encoding"] == "trig" and kwargs["passive_torque_limit"] == 0.5
    assert (kwargs["velocity_limit"], kwargs["velocity_limit_terminate"], kwargs["substeps"]) == (20.0, True, 5)
    env = make_env(cfg, num_envs=4)
    check_env_specs(env)
    assert env.base_env.plant == PlantParams.from_preset("design_C.1/model_1.0")
    assert env.base_env.torque_limit == limits
    actor, _ = make_actor_critic(cfg, env)
    td = actor(env.reset())
    assert td["action"].shape == (4, 2)


def test_other_presets_keep_the_simulation_env():
    kwargs = env_kwargs(compose_config(["env=icra2025_trig"]))
    assert kwargs["plant"] == "design_C.1/model_1.1" and kwargs["passive_torque_limit"] == 0.0
    assert kwargs["velocity_limit"] is None and kwargs["position_limit"] is None


def test_position_limit_from_the_config():
    overrides = ["env=hardware2025", "env.encoding=trig_unwrapped", "env.position_limit.limit=10.995574287564276",
                 "env.position_limit.penalty=10"]
    kwargs = env_kwargs(validate_config(compose_config(overrides)))
    assert (kwargs["position_limit"], kwargs["position_limit_terminate"], kwargs["position_limit_penalty"]) == (
        3.5 * math.pi, True, 10.0
    )
    assert kwargs["encoding"] == "trig_unwrapped"


@pytest.mark.parametrize(
    "override, field",
    [
        ("env.plant=model_9", "env.plant"),
        ("env.passive_torque_limit=-0.5", "env.passive_torque_limit"),
        ("env.velocity_limit.limit=0", "env.velocity_limit.limit"),
        ("env.velocity_limit.penalty=-1", "env.velocity_limit.penalty"),
        ("env.position_limit.limit=-1", r"position_limit.limit: must be a number >= π \(rad.* or inf \(off\), got -1"),
        ("env.position_limit.limit=3.0", r"env.position_limit.limit: must be a number >= π .* got 3.0"),
        ("env.position_limit.limit={kind:steps,values:[inf,3.0],at:[9]}", r"position_limit.limit.values\[1\]: .*3.0"),
        ("env.position_limit.limit={kind:linear,start:inf,end:11.0}", r"position_limit.limit.start: must be a finite"),
        ("env.velocity_limit.limit=-inf", r"env.velocity_limit.limit: must be a finite number or inf"),
        ("env.position_limit.penalty=-1", "env.position_limit.penalty"),
        ("env.position_limit.penalty={kind:steps,values:[0.0,-1.0],at:[9]}", r"position_limit.penalty.values\[1\]"),
        ("env.encoding=polar", r"env.encoding.*trig_unwrapped"),
    ],
)
def test_hardware_fields_are_validated(override, field):
    with pytest.raises(ConfigError, match=field):
        validate_config(compose_config(["env=hardware2025", override]))


@pytest.mark.parametrize("name", ["velocity_limit", "position_limit"])
@pytest.mark.parametrize("penalty", ["0", "{kind:steps,values:[0.0,0.0],at:[1000]}"])
def test_a_joint_limit_that_does_nothing_is_rejected(name, penalty):
    cfg = compose_config(
        ["env=hardware2025", f"env.{name}.limit=20", f"env.{name}.terminate=false", f"env.{name}.penalty={penalty}"]
    )
    with pytest.raises(
        ConfigError, match=f"env.{name}: a limit with terminate=false and a penalty of 0 throughout does nothing"
    ):
        validate_config(cfg)


def test_a_joint_limit_whose_penalty_starts_at_zero_is_accepted():
    validate_config(
        compose_config(
            [
                "env=hardware2025",
                "env.position_limit.limit=11.0",
                "env.position_limit.terminate=false",
                "env.position_limit.penalty={kind:steps,values:[0.0,10.0],at:[1000]}",
            ]
        )
    )


# ---------------------------------------------------------------------------------- friction and substeps
def _set_and_step(env: DoublePendulumEnv, state: torch.Tensor, action: torch.Tensor, steps: int) -> torch.Tensor:
    td = env.reset(TensorDict({"state": state}, batch_size=env.batch_size), set_state=True)
    for _ in range(steps):
        td = env.step(td.set("action", action))["next"]
    return td["state"]


def test_substeps_equal_repeated_short_steps_bit_for_bit():
    x0 = torch.tensor([[0.5, -0.3, 0.05, -0.05], [3.1426, 0.0, 0.0, 0.0], [1.0, 2.0, 3.0, -4.0]], dtype=torch.float64)
    action = torch.tensor([[0.3, -0.2], [0.0, 0.0], [1.0, -1.0]], dtype=torch.float64)
    kw = {"batch_size": (3,), "dtype": torch.float64, "passive_torque_limit": 0.5}
    coarse = DoublePendulumEnv("acrobot", "design_C.1/model_1.0", dt=0.01, substeps=5, **kw)
    fine = DoublePendulumEnv("acrobot", "design_C.1/model_1.0", dt=0.002, **kw)
    assert torch.equal(_set_and_step(coarse, x0, action, 3), _set_and_step(fine, x0, action, 15))


def test_coulomb_friction_stops_slow_motion_only_with_substeps():
    # gravity-compensated (both joints driven by −G(q0)), starting at q̇ = (0.05, −0.05): the friction torque
    # cf·arctan(100 q̇) should stop the joints within 0.1 s, as in the 2 ms evaluation plant. One RK4 step of
    # 10 ms is unstable on that term near q̇ = 0 (λ·dt ≈ 11 > 2.8) and slides on at |q̇| ≈ 0.02-0.03 rad/s.
    from areapo_torchrl.envs.dynamics import gravity_vector

    plant = PlantParams.from_preset("design_C.1/model_1.0")
    x0 = torch.tensor([[0.5, -0.3, 0.05, -0.05]], dtype=torch.float64)
    torque = -gravity_vector(x0[:, :2], plant)
    kw = {"batch_size": (1,), "dtype": torch.float64, "action_mode": "joint_torque"}
    speeds = {
        n: _set_and_step(DoublePendulumEnv("double_pendulum", plant, dt=0.01, substeps=n, **kw), x0, torque, 50)[
            0, 2:
        ].abs().max().item()
        for n in (1, 5)
    }
    assert speeds[5] < 1e-3 and speeds[1] > 0.01, speeds


def test_friction_at_zero_velocity_is_zero():
    from areapo_torchrl.envs.dynamics import friction_vector, gravity_vector

    plant = PlantParams.from_preset("design_C.1/model_1.0")
    assert torch.equal(friction_vector(torch.zeros(3, 2), plant), torch.zeros(3, 2))
    at_rest = torch.tensor([[0.5, -0.3, 0.0, 0.0]])
    torque = -gravity_vector(at_rest[:, :2], plant)
    env = DoublePendulumEnv("double_pendulum", plant, dt=0.01, batch_size=(1,), action_mode="joint_torque")
    assert torch.equal(_set_and_step(env, at_rest, torque, 20), at_rest)  # balanced and at rest: stays put


# what each robot's hardware experiment adds to the three presets: its late schedules (docs/hardware_stage.md)
HARDWARE_EXPERIMENT_SCHEDULES = {
    "acrobot": [
        "algo.total_frames=48000000",
        "env.reward.uptime_bonus={kind:steps,values:[0.0,1.0],at:[40000000]}",
        "env.reward.alpha={kind:steps,values:[0.001,0.0001],at:[40000000]}",
    ],
    "pendubot": [
        "algo.total_frames=56000000",
        "algo.tau={kind:steps,values:[1.5,0.5],at:[40000000]}",
        "env.reward.uptime_bonus={kind:steps,values:[0.0,1.0],at:[48000000]}",
        "env.reward.alpha={kind:steps,values:[0.001,0.0001],at:[48000000]}",
    ],
}


def assert_preset_is_spelled(name: str, spelled: list[str]) -> dict:
    """``+experiment=<name>`` composes to the same config as the overrides ``spelled``, but for its run name
    (``<name>_seed0``); returns the preset's config."""
    preset = OmegaConf.to_container(compose_config([f"+experiment={name}"]), resolve=True)
    composed = OmegaConf.to_container(compose_config(spelled), resolve=True)
    assert preset.pop("run_name") == f"{name}_seed0"
    composed.pop("run_name")
    assert preset == composed
    return preset


def preset_schedules(name: str) -> RunSchedules:
    """The schedules of ``+experiment=<name>``, validated."""
    return RunSchedules.from_config(validate_config(compose_config([f"+experiment={name}"])))


def assert_randomised_from(schedules: RunSchedules, frames: int, scale: float) -> None:
    """The nominal plant (randomisation scale 0) until the batch before ``frames``, ``scale`` from there."""
    assert schedules.values(frames - 8192)["env.randomization.scale"] == 0.0
    assert schedules.values(frames)["env.randomization.scale"] == scale


@pytest.mark.parametrize("robot", ["acrobot", "pendubot"])
def test_the_one_command_hardware_experiment_is_the_three_presets_with_the_hardware_evaluation(robot):
    """The preset is the robot, env and algo presets with the hardware evaluation, its schedules, and kept
    checkpoints (which recipes/select_checkpoint.py chooses among)."""
    preset = assert_preset_is_spelled(
        f"{robot}_hardware",
        [f"robot={robot}", "env=hardware2025", "algo=hardware2025", "eval.protocol=hardware_2025",
         "checkpoint.keep=true"]
        + HARDWARE_EXPERIMENT_SCHEDULES[robot],
    )
    annealed = {"kind": "cosine", "start": 5e-4, "end": 5e-5, "begin": 20_000_000, "until": 40_000_000}
    assert preset["algo"]["lr"] == annealed
    assert preset["algo"]["total_frames"] == {"acrobot": 48_000_000, "pendubot": 56_000_000}[robot]
    validate_config(compose_config([f"+experiment={robot}_hardware"]))


def test_the_randomised_acrobot_experiment_is_the_hardware_one_randomised_from_48m_on():
    """``+experiment=acrobot_hardware_randomized``: the acrobot hardware recipe to 60M frames, with the robustness
    ranges switched on at 48M (docs/hardware_stage.md#randomisation-from-a-frame-on); nothing else differs."""
    switch = "{kind:steps,values:[0.0,1.0],at:[48000000]}"
    assert_preset_is_spelled(
        "acrobot_hardware_randomized",
        [
            "+experiment=acrobot_hardware",
            "algo.total_frames=60000000",
            "env.randomization.preset=robustness_2025",
            f"env.randomization.scale={switch}",
        ],
    )
    cfg = validate_config(compose_config(["+experiment=acrobot_hardware_randomized"]))
    assert env_kwargs(cfg)["randomization"]["preset"] == "robustness_2025"
    assert env_kwargs(cfg)["randomization_scale"] == 1.0  # built with the transform; nominal plants until 48M
    assert RunSchedules.from_config(cfg).values(48_000_000 - 8192)["env.randomization.scale"] == 0.0


def test_the_28m_randomised_acrobot_experiment_is_the_randomised_one_on_a_compressed_schedule():
    """``+experiment=acrobot_hardware_randomized_28m`` (the recipe of pretrained:acrobot-hardware-randomized): the
    randomised acrobot recipe with the lr annealed over 8-18M, b = 1 and α = 1e-4 from 18M, half the robustness
    ranges from 21M, 28M frames and a kept checkpoint every 1M; nothing else differs."""
    assert_preset_is_spelled(
        "acrobot_hardware_randomized_28m",
        [
            "+experiment=acrobot_hardware_randomized",
            "algo.total_frames=28000000",
            "algo.lr.begin=8000000",
            "algo.lr.until=18000000",
            "env.reward.uptime_bonus.at=[18000000]",
            "env.reward.alpha.at=[18000000]",
            "env.randomization.scale.values=[0.0,0.5]",
            "env.randomization.scale.at=[21000000]",
            "checkpoint.interval_frames=1000000",
        ],
    )
    schedules = preset_schedules("acrobot_hardware_randomized_28m")
    assert_randomised_from(schedules, 21_000_000, 0.5)
    assert schedules.values(18_000_000)["env.reward.uptime_bonus"] == 1.0
    assert schedules.values(18_000_000)["algo.lr"] == pytest.approx(5e-5)


def test_the_late_limit_acrobot_experiment_is_the_hardware_one_with_the_position_limit_from_40m():
    """``+experiment=acrobot_hardware_late_limit``: the acrobot hardware recipe with the position limit (3.5π,
    terminate, penalty 10) switched on at 40M and a kept checkpoint every 1M; nothing else differs, and before 40M
    the limit is off (the env still holds the transform, which acts only where the bound is finite)."""
    assert_preset_is_spelled(
        "acrobot_hardware_late_limit",
        [
            "+experiment=acrobot_hardware",
            "env.position_limit.limit={kind:steps,values:[inf,10.995574287564276],at:[40000000]}",
            "env.position_limit.penalty={kind:steps,values:[0.0,10.0],at:[40000000]}",
            "checkpoint.interval_frames=1000000",
        ],
    )
    schedules = preset_schedules("acrobot_hardware_late_limit")
    before, after = schedules.values(40_000_000 - 8192), schedules.values(40_000_000)
    assert before["env.position_limit.limit"] == math.inf and before["env.position_limit.penalty"] == 0.0
    assert after["env.position_limit.limit"] == pytest.approx(3.5 * math.pi)
    assert after["env.position_limit.penalty"] == 10


def test_the_late_limit_randomised_acrobot_experiment_adds_half_width_plants_from_48m():
    """``+experiment=acrobot_hardware_late_limit_randomized`` (the recipe of pretrained:acrobot-hardware): the
    late-limit recipe to 60M, with plants from half the robustness ranges from 48M; nothing else differs."""
    assert_preset_is_spelled(
        "acrobot_hardware_late_limit_randomized",
        [
            "+experiment=acrobot_hardware_late_limit",
            "algo.total_frames=60000000",
            "+env.randomization.preset=robustness_2025",
            "env.randomization.scale={kind:steps,values:[0.0,0.5],at:[48000000]}",
        ],
    )
    schedules = preset_schedules("acrobot_hardware_late_limit_randomized")
    assert_randomised_from(schedules, 48_000_000, 0.5)
    assert schedules.values(48_000_000)["env.position_limit.limit"] == pytest.approx(3.5 * math.pi)


def test_env_compile_dynamics_reaches_the_training_env():
    cfg = validate_config(compose_config(["+experiment=acrobot_hardware", "env.compile_dynamics=true"]))
    assert env_kwargs(cfg)["compile_dynamics"] is True
    assert make_env(cfg, num_envs=2).base_env.compile_dynamics  # compiled at its first step
    assert env_kwargs(validate_config(compose_config(["+experiment=acrobot_hardware"])))["compile_dynamics"] is False
