"""Schedules over frames (training.schedules, pure) and where the recipe applies them (training.scheduled_values)."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from areapo_torchrl.training.builders import make_actor_critic, make_env, make_estimator, make_loss, make_optimizer
from areapo_torchrl.training.scheduled_values import (
    RESUME_MAY_EXTEND,
    RunSchedules,
    build_value,
    resume_may_extend,
    run_schedules,
)
from areapo_torchrl.training.schedules import ScheduleError, checked_schedule, parse_schedule
from areapo_torchrl.transforms import (
    BernoulliTruncation,
    DisturbanceReset,
    PositionLimit,
    QuadraticCostReward,
    UptimeBonus,
    VelocityLimit,
)

CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"


# ----------------------------------------------------------------------------------------------- pure values
def test_plain_values_are_constant():
    assert parse_schedule(5e-4, name="algo.lr").value(0) == 5e-4
    assert parse_schedule(5e-4, name="algo.lr")(10**9) == 5e-4
    q = parse_schedule([100, 100, 4, 2], name="q", size=4)
    assert q(123) == (100.0, 100.0, 4.0, 2.0) and q.is_constant
    assert parse_schedule({"kind": "constant", "value": 0.3}, name="x")(7) == 0.3


def test_linear_runs_from_start_at_begin_to_end_at_until_and_holds_outside():
    s = parse_schedule({"kind": "linear", "start": 1.0, "end": 0.0, "begin": 100, "until": 300}, name="x")
    assert [s(f) for f in (0, 100, 200, 250, 300, 10**6)] == [1.0, 1.0, 0.5, 0.25, 0.0, 0.0]
    assert not s.is_constant


def test_cosine_is_the_half_cosine_between_its_ends():
    s = parse_schedule({"kind": "cosine", "start": 5e-4, "end": 5e-5}, name="lr", until=1000)
    assert s(0) == pytest.approx(5e-4) and s(1000) == pytest.approx(5e-5) and s(2000) == pytest.approx(5e-5)
    assert s(500) == pytest.approx((5e-4 + 5e-5) / 2)
    f = 250
    assert s(f) == pytest.approx(5e-5 + (5e-4 - 5e-5) * 0.5 * (1 + math.cos(math.pi * f / 1000)))
    values = [s(f) for f in range(0, 1001, 50)]
    assert all(b < a for a, b in itertools.pairwise(values))


def test_steps_switch_exactly_at_their_frames():
    s = parse_schedule({"kind": "steps", "values": [1.5, 0.5, 0.1], "at": [1000, 3000]}, name="tau")
    assert [s(f) for f in (0, 999, 1000, 2999, 3000, 10**9)] == [1.5, 1.5, 0.5, 0.5, 0.1, 0.1]
    assert s.highest() == 1.5 and s.extremes() == (1.5, 0.5, 0.1)


def test_vector_schedules_are_element_wise():
    s = parse_schedule(
        {"kind": "linear", "start": [100, 100, 4, 2], "end": [50, 50, 4, 0]}, name="q", size=4, until=100
    )
    assert s(50) == (75.0, 75.0, 4.0, 1.0)
    assert s.highest() == (100.0, 100.0, 4.0, 2.0)


def test_begin_and_until_default_to_the_run_and_the_spec_overrides_them():
    spec = {"kind": "linear", "start": 0.0, "end": 1.0}
    s = parse_schedule(spec, name="b", begin=1000, until=3000)
    assert (s.begin, s.until, s(2000)) == (1000, 3000, 0.5)
    s = parse_schedule({**spec, "until": 2000}, name="b", begin=1000, until=3000)
    assert s(2000) == 1.0


@pytest.mark.parametrize(
    "spec",
    [
        3e-4,
        {"kind": "constant", "value": 0.1},
        {"kind": "cosine", "start": 5e-4, "end": 5e-5, "begin": 10, "until": 90},
        {"kind": "steps", "values": [[1, 2, 3, 4], [5, 6, 7, 8]], "at": [50]},
    ],
)
def test_to_dict_reads_back_the_same_schedule(spec):
    size = 4 if isinstance(spec, dict) and spec.get("kind") == "steps" else None
    s = parse_schedule(spec, name="x", size=size, until=100)
    again = parse_schedule(s.to_dict(), name="x", size=size)
    assert again == s and all(again(f) == s(f) for f in range(0, 120, 7))


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ({"kind": "exponential", "start": 1, "end": 2}, r"^x\.kind: must be one of \['constant', 'linear'"),
        ({"kind": "linear", "start": 1}, r"^x: a linear schedule needs \['end'\]"),
        ({"kind": "linear", "start": 1, "end": 0, "stop": 5}, r"^x: .*unknown keys \['stop'\]"),
        ({"kind": "steps", "values": [1, 2, 3], "at": [20, 10]}, r"^x\.at: the switch frames must be strictly"),
        ({"kind": "steps", "values": [1, 2, 3], "at": [10]}, r"^x\.at: must be a list of 2 switch frames"),
        ({"kind": "steps", "values": [1, 2], "at": [-5]}, r"^x\.at: must be frame counts"),
        ({"kind": "linear", "start": 1, "end": 0, "begin": 50, "until": 50}, r"^x\.until: must be a frame count >"),
        ({"kind": "cosine", "start": "a", "end": 0}, r"^x\.start: must be a finite number"),
        ("fast", r"^x: must be a finite number"),
        (float("nan"), r"^x: must be a finite number"),
    ],
)
def test_bad_specs_name_the_field(spec, message):
    with pytest.raises(ScheduleError, match=message):
        parse_schedule(spec, name="x", until=100)


def test_an_infinite_value_only_where_allowed_and_never_at_a_linear_end():
    off_then_on = {"kind": "steps", "values": [math.inf, 11.0], "at": [100]}
    schedule = parse_schedule(off_then_on, name="limit", infinite=True)
    assert [schedule.value(f) for f in (0, 99, 100)] == [math.inf, math.inf, 11.0]
    assert (schedule.lowest(), schedule.highest()) == (11.0, math.inf)
    assert parse_schedule(math.inf, name="limit", infinite=True).value(5) == math.inf
    with pytest.raises(ScheduleError, match=r"^limit\.values\[0\]: must be a finite number, got inf"):
        parse_schedule(off_then_on, name="limit")
    with pytest.raises(ScheduleError, match=r"^limit\.start: must be a finite number, got inf"):
        parse_schedule({"kind": "linear", "start": math.inf, "end": 11.0}, name="limit", until=10, infinite=True)
    with pytest.raises(ScheduleError, match=r"^limit: must be a finite number or inf \(off; \.inf in YAML\), got -inf"):
        parse_schedule(-math.inf, name="limit", infinite=True)


def test_a_vector_schedule_needs_vectors_of_its_size():
    with pytest.raises(ScheduleError, match=r"^q\.end: must be a list of 4 finite numbers"):
        parse_schedule({"kind": "linear", "start": [1, 2, 3, 4], "end": [1, 2, 3]}, name="q", size=4, until=9)


def test_an_until_is_needed_when_the_run_gives_none():
    with pytest.raises(ScheduleError, match=r"^x\.until: must be given"):
        parse_schedule({"kind": "linear", "start": 1, "end": 0}, name="x")


def test_problems_name_each_value_out_of_range():
    def ok(v):
        return v >= 0

    def schedule_problems(spec, **kwargs):
        return checked_schedule(spec, **kwargs)[1]

    tau = {"kind": "linear", "start": 1.0, "end": -0.1}
    assert schedule_problems(tau, name="algo.tau", ok=ok, allowed="a number >= 0", until=10) == [
        "algo.tau.end: must be a number >= 0, got -0.1"
    ]
    steps = {"kind": "steps", "values": [0.5, -1, 0.1], "at": [1, 2]}
    assert schedule_problems(steps, name="t", ok=ok, allowed=">= 0") == ["t.values[1]: must be >= 0, got -1.0"]
    assert schedule_problems(-3, name="t", ok=ok, allowed=">= 0") == ["t: must be >= 0, got -3.0"]
    cosine = {"kind": "cosine", "start": 1, "end": 0}
    assert schedule_problems(cosine, name="t", ok=ok, allowed=">= 0", until=5) == []


def test_checked_schedule_returns_the_parsed_schedule_only_without_problems():
    steps = {"kind": "steps", "values": [0.0, 1.0], "at": [4]}
    schedule, problems = checked_schedule(steps, name="b", ok=lambda v: v >= 0, allowed=">= 0", until=10)
    assert problems == [] and schedule == parse_schedule(steps, name="b", until=10)
    assert not schedule.is_constant and schedule.highest() == 1.0
    assert checked_schedule(steps, name="b", ok=lambda v: v > 0, allowed="> 0") == (
        None,
        ["b.values[0]: must be > 0, got 0.0"],
    )
    bad_kind, problems = checked_schedule({"kind": "wave"}, name="b", ok=lambda v: True, allowed="any")
    assert bad_kind is None and len(problems) == 1 and "'wave'" in problems[0]


# ----------------------------------------------------------------------------------------------- applied to a run
def _config(overrides):
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return compose("train", overrides=["+experiment=smoke", "logger=none", *overrides])


def _transform(env, kind):
    return next(m for m in env.transform.modules() if isinstance(m, kind))


def test_every_scheduled_value_reaches_its_part():
    cfg = _config(
        [
            "algo.lr={kind:linear,start:1e-3,end:1e-4,until:1000}",
            "algo.tau={kind:steps,values:[1.5,0.2],at:[500]}",
            "env.p_trunc={kind:linear,start:0.01,end:0.03,until:1000}",
            "env.reward.alpha={kind:steps,values:[1e-3,1e-4],at:[500]}",
            "env.reward.r={kind:linear,start:0.0,end:2.0,until:1000}",
            "env.reward.uptime_bonus={kind:steps,values:[0.0,1.0],at:[500]}",
            "env.disturbance_reset.probability={kind:linear,start:0.0,end:0.8,until:1000}",
            "~env.reward.q",
            "+env.reward.q={kind:linear,start:[100,100,4,2],end:[0,0,4,2],until:1000}",
            "env.velocity_limit.limit={kind:steps,values:[inf,20.0],at:[500]}",
            "env.velocity_limit.penalty={kind:linear,start:0.0,end:10.0,until:1000}",
            "env.position_limit.limit={kind:linear,start:30.0,end:11.0,until:1000}",
            "env.position_limit.penalty=5.0",
        ]
    )
    # built at each schedule's largest value: the uptime bonus, 0 at the start, is in the env; a limit's bound at
    # its smallest: both limits are there, though the velocity limit is off (+∞) until frame 500
    assert build_value(cfg, "env.reward.uptime_bonus") == 1.0 and build_value(cfg, "algo.lr") == 1e-3
    assert build_value(cfg, "env.velocity_limit.limit") == 20.0 and build_value(cfg, "env.position_limit.limit") == 11.0
    env = make_env(cfg, num_envs=2)
    actor, critic = make_actor_critic(cfg, env)
    estimator = make_estimator(cfg, critic)
    optimizer = make_optimizer(cfg, make_loss(cfg, actor, critic, estimator))
    schedules = RunSchedules.from_config(cfg)
    metrics = schedules.apply(500, optimizer, estimator, env)
    reward, bonus, truncation, disturbance = (
        _transform(env, k) for k in (QuadraticCostReward, UptimeBonus, BernoulliTruncation, DisturbanceReset)
    )
    assert all(g["lr"] == pytest.approx(5.5e-4) for g in optimizer.param_groups)
    assert estimator.tau == 0.2
    assert truncation.p == pytest.approx(0.02)
    assert (reward.alpha, reward.r_weight, bonus.bonus) == (1e-4, 1.0, 1.0)
    assert reward.q_weights.tolist() == [50.0, 50.0, 4.0, 2.0]
    assert disturbance.probability == pytest.approx(0.4)
    velocity_limit, position_limit = _transform(env, VelocityLimit), _transform(env, PositionLimit)
    assert (velocity_limit.limit, velocity_limit.penalty) == (20.0, 5.0)
    assert (position_limit.limit, position_limit.penalty) == (20.5, 5.0)
    assert metrics == pytest.approx(
        {
            "train/lr": 5.5e-4,
            "train/tau": 0.2,
            "env/p_trunc": 0.02,
            "env/reward_alpha": 1e-4,
            "env/reward_q0": 50.0,
            "env/reward_q1": 50.0,
            "env/reward_q2": 4.0,
            "env/reward_q3": 2.0,
            "env/reward_r": 1.0,
            "env/uptime_bonus": 1.0,
            "env/randomization_scale": 1.0,
            "env/disturbance_reset": 0.4,
            "env/velocity_limit": 20.0,
            "env/velocity_limit_penalty": 5.0,
            "env/position_limit": 20.5,
            "env/position_limit_penalty": 5.0,
        }
    )
    schedules.apply(0, optimizer, estimator, env)
    assert (bonus.bonus, estimator.tau, truncation.p, disturbance.probability) == (0.0, 1.5, 0.01, 0.0)
    assert (velocity_limit.limit, velocity_limit.penalty, position_limit.limit) == (math.inf, 0.0, 30.0)
    # the env's reward follows: with b = 0 the bonus transform adds nothing
    rollout = env.rollout(3, break_when_any_done=False)
    state, torque = rollout.get(("next", "state")), rollout.get(("next", "applied_torque"))
    torch.testing.assert_close(rollout.get(("next", "reward")), reward.reward(state, torque))


def test_a_resumed_run_follows_its_checkpoints_schedules_and_a_fine_tune_starts_its_own():
    cfg = _config(["algo.lr={kind:cosine,start:1e-3,end:1e-4}", "algo.total_frames=8192"])
    saved = RunSchedules.from_config(cfg).state_dict()
    assert saved["algo.lr"] == {"kind": "cosine", "start": 1e-3, "end": 1e-4, "begin": 0, "until": 8192}
    longer = _config(["algo.lr={kind:cosine,start:1e-3,end:1e-4}", "algo.total_frames=16384"])
    longer.resume = "x.pt"
    resumed = run_schedules(longer, {"frames": 4096, "schedules": saved, "config": OmegaConf.to_container(cfg)})
    assert resumed.schedules["algo.lr"].until == 8192  # resume (with more frames): the checkpoint's schedule
    assert resume_may_extend({"frames": 4096, "schedules": saved}) == RESUME_MAY_EXTEND
    assert set(RESUME_MAY_EXTEND) == set(saved)  # every scheduled field
    assert resume_may_extend({"frames": 4096}) == ()  # before schedules: constants, nothing to extend
    old = run_schedules(longer, {"frames": 4096})  # a checkpoint from before schedules: the config's, from frame 0
    assert (old.schedules["algo.lr"].begin, old.schedules["algo.lr"].until) == (0, 16384)
    longer.resume = None
    longer.init_from = "x.pt"
    fine_tune = run_schedules(longer, {"frames": 4096})
    assert (fine_tune.schedules["algo.lr"].begin, fine_tune.schedules["algo.lr"].until) == (4096, 16384)


def test_extending_a_schedule_checks_every_trained_batch_and_only_scheduled_fields():
    cfg = _config(["algo.total_frames=8192"])
    saved = RunSchedules.from_config(cfg)  # constant lr 5e-4, tau 1.5
    steps = "algo.lr={kind:steps,values:[5e-4,1e-4],at:[4096]}"
    later = RunSchedules.from_config(_config(["algo.total_frames=8192", steps]))
    extended = saved.extended_by(later, ["algo.lr"], trained_frames=4096, frames_per_batch=1024)
    assert [extended.values(f)["algo.lr"] for f in (0, 3072, 4096)] == [5e-4, 5e-4, 1e-4]
    # with 5 batches trained (the last one from frame 4096) the switch at 4096 is in the past: refused
    with pytest.raises(ValueError, match=r"algo\.lr .*gives 0\.0001 at frame 4096, where the checkpoint's run used"):
        saved.extended_by(later, ["algo.lr"], trained_frames=5120, frames_per_batch=1024)
    with pytest.raises(ValueError, match=r"only the schedules of \['algo\.lr', 'algo\.tau', .*algo\.lmbda"):
        saved.extended_by(saved, ["algo.lmbda"], trained_frames=0, frames_per_batch=1024)
    bonus = "env.reward.uptime_bonus={kind:steps,values:[0.0,1.0],at:[4096]}"
    shaped = RunSchedules.from_config(_config(["algo.total_frames=8192", bonus]))
    extended = saved.extended_by(shaped, ["env.reward.uptime_bonus"], trained_frames=4096, frames_per_batch=1024)
    assert [extended.values(f)["env.reward.uptime_bonus"] for f in (3072, 4096)] == [0.0, 1.0]
    with pytest.raises(ValueError, match=r"env\.reward\.uptime_bonus .*gives 1\.0 at frame 4096"):
        saved.extended_by(shaped, ["env.reward.uptime_bonus"], trained_frames=5120, frames_per_batch=1024)
    # a truncation added to a run that had none would draw from the env's generator: refused even after the frames
    untruncated = RunSchedules.from_config(_config(["algo.total_frames=8192", "env.p_trunc=0.0"]))
    truncating = "env.p_trunc={kind:steps,values:[0.0,0.01],at:[8192]}"
    later_truncation = RunSchedules.from_config(_config(["algo.total_frames=8192", truncating]))
    with pytest.raises(ValueError, match=r"env\.p_trunc = 0 throughout.*random draws.*init_from="):
        untruncated.extended_by(later_truncation, ["env.p_trunc"], trained_frames=4096, frames_per_batch=1024)
    p = saved.values(0)["env.p_trunc"]
    assert p > 0
    more = RunSchedules.from_config(
        _config(["algo.total_frames=8192", f"env.p_trunc={{kind:steps,values:[{p},0.02],at:[8192]}}"])
    )
    assert (
        saved.extended_by(more, ["env.p_trunc"], trained_frames=4096, frames_per_batch=1024).values(8192)["env.p_trunc"]
        == 0.02
    )


def test_a_limit_switched_on_late_extends_a_run_without_it_and_old_checkpoints_keep_their_limits():
    unlimited = _config(["algo.total_frames=8192"])
    assert build_value(unlimited, "env.position_limit.limit") is None  # null: no PositionLimit in the env
    saved = RunSchedules.from_config(unlimited)
    assert saved.values(0)["env.position_limit.limit"] == math.inf
    late = ["env.position_limit.limit={kind:steps,values:[inf,11.0],at:[4096]}", "env.position_limit.penalty=0.0"]
    later = RunSchedules.from_config(_config(["algo.total_frames=8192", *late]))
    extended = saved.extended_by(later, ["env.position_limit.limit"], trained_frames=4096, frames_per_batch=1024)
    assert [extended.values(f)["env.position_limit.limit"] for f in (3072, 4096)] == [math.inf, 11.0]
    with pytest.raises(ValueError, match=r"env\.position_limit\.limit .*gives 11\.0 at frame 4096"):
        saved.extended_by(later, ["env.position_limit.limit"], trained_frames=5120, frames_per_batch=1024)
    # a checkpoint saved before the limits were scheduled resumes with the limit its config trained with
    limited = _config(["algo.total_frames=8192", "env.position_limit.limit=11.0", "env.position_limit.penalty=10.0"])
    state = {k: v for k, v in RunSchedules.from_config(limited).state_dict().items() if "_limit." not in k}
    assert RunSchedules.from_state_dict(state, limited).values(0)["env.position_limit.limit"] == 11.0
    assert RunSchedules.from_state_dict(state, limited).values(0)["env.position_limit.penalty"] == 10.0
    assert RunSchedules.from_state_dict(state).values(0)["env.position_limit.limit"] == math.inf  # no config: off
