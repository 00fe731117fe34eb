"""The training recipe: configs (Table I defaults, presets, validation), an end-to-end smoke run (CLI, offline
wandb, checkpoints that evaluate), resume equivalence, determinism, the evaluation log, multi-process collection,
schedules, stopping with SIGINT / SIGTERM, learning."""

from __future__ import annotations

import itertools
import json
import math
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra_recipe import run_hydra_recipe
from omegaconf import OmegaConf

from areapo_torchrl.checkpoint import CheckpointError, export_policy, load_checkpoint
from areapo_torchrl.evaluation import PolicyController, load_controller
from areapo_torchrl.evaluation.controllers import PRETRAINED_DIR
from areapo_torchrl.evaluation.evaluation_log import EVALUATIONS_CSV, read_evaluation_log
from areapo_torchrl.modules.networks import PolicyNetwork
from areapo_torchrl.training import loop
from areapo_torchrl.training.config_validation import ConfigError, validate_config
from areapo_torchrl.training.loop import train
from areapo_torchrl.training.scheduled_values import RunSchedules

PROJECT_ROOT = Path(__file__).resolve().parents[1]
CONFIG_DIR = PROJECT_ROOT / "configs"
REPORT_TEX = PROJECT_ROOT.parent / "shared" / "spec" / "paper_icra2025_report.tex"

# the smoke experiment with even fewer frames: 8 envs × 32 steps, 4 iterations, cheap evaluation
TINY = [
    "+experiment=smoke",
    "logger=none",
    "progress_bar=false",
    "eval.kind=mean_reward",
    "eval.mean_reward_steps=50",
    "algo.num_envs=8",
    "algo.rollout_steps=32",
    "algo.minibatch_size=64",
    "algo.total_frames=1024",
    "eval.interval_frames=512",
    "checkpoint.interval_frames=0",
]


def compose_config(overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return compose("train", overrides=overrides)


def _state(path: Path) -> dict:
    return torch.load(path, map_location="cpu", weights_only=True)


def _without_timing(history: list[dict]) -> list[dict]:
    return [
        {k: v for k, v in h.items() if k != "train/frames_per_s" and not k.startswith("train/time_")} for h in history
    ]


def _assert_same_tensors(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        assert torch.equal(a[key], b[key]), key


# ----------------------------------------------------------------------------------------------- configs
def _table_one() -> dict[str, str]:
    """Table I of the ICRA 2025 report: {hyperparameter name: value as written}."""
    if not REPORT_TEX.is_file():
        pytest.skip(f"{REPORT_TEX} not found (the ../shared folder is absent)")
    tex = REPORT_TEX.read_text()
    body = tex.split("Hyperparmeters used for training")[1].split(r"\midrule")[1].split(r"\bottomrule")[0]
    cells = [c.strip() for row in body.split(r"\\") for c in row.split("&")]
    pairs = {cells[i]: cells[i + 1] for i in range(0, len(cells) - 1, 2) if cells[i]}
    assert len(pairs) == 17, pairs
    return pairs


def _tex_value(text: str):
    if text in ("True", "False"):
        return text == "True"
    match = re.fullmatch(r"\$(\d+)\\mathrm\{e\}\{(-?\d+)\}\$", text)
    return float(f"{match[1]}e{match[2]}") if match else float(text)


TABLE_ONE_FIELDS = {
    r"temperature $\tau$": "algo.tau",
    r"reward GAE $\lambda$": "algo.lmbda",
    r"entropy GAE $\lambda_e$": "algo.entropy_lmbda",
    r"PPO clip range $\epsilon$": "algo.clip_epsilon",
    r"gain step size $\eta$": "algo.gain_step_size",
    "learning rate": "algo.lr",
    r"$p_\text{trunc}$": "env.p_trunc",
    "EAPO $c_2$": "algo.entropy_critic_coeff",
    "log std. init.": "algo.log_std_init",
    "adv. minibatch norm.": "algo.normalize_advantage",
    "max grad. norm.": "algo.max_grad_norm",
    "num. envs.": "algo.num_envs",
    "num. rollout steps": "algo.rollout_steps",
    "num. epochs": "algo.epochs",
    "batch size": "algo.minibatch_size",
    "vf. coef.": "algo.critic_coeff",
}


def test_recipe_none_is_table_one_of_the_report():
    """``recipe=none``: the config groups alone, the report's Table I (the default recipe is the one-run's)."""
    table = _table_one()
    cfg = compose_config(["recipe=none"])
    for name, field in TABLE_ONE_FIELDS.items():
        assert OmegaConf.select(cfg, field) == _tex_value(table[name]), (name, field)
    # reset noise: the text's σ = 6.0 by default, Table I's "variance 4.0" as env=icra2025_var4
    assert cfg.env.reset_std == 6.0
    var4 = compose_config(["recipe=none", "env=icra2025_var4"])
    assert var4.env.reset_std**2 == _tex_value(table["reset noise variance"])
    # the rest of the report's run: pendubot, 30M frames, 256/512 ReLU nets, Q, α, no torque term, v_max 30
    assert (cfg.robot.name, cfg.algo.total_frames) == ("pendubot", 30_000_000)
    assert (list(cfg.algo.policy_hidden_sizes), list(cfg.algo.critic_hidden_sizes)) == (
        [256, 256],
        [512, 512],
    )
    assert (list(cfg.env.reward.q), cfg.env.reward.alpha, cfg.env.reward.r) == ([100, 100, 4, 2], 0.001, 0.0)
    assert (cfg.env.max_velocity, cfg.env.dt, cfg.algo.adam_eps) == (30.0, 0.01, 1e-5)
    assert (cfg.collector.name, cfg.logger.backend, cfg.logger.mode) == ("single", "wandb", "offline")


@pytest.mark.parametrize(
    "overrides",
    [
        [],
        ["robot=acrobot"],
        ["+experiment=smoke"],
        ["+experiment=iros2024"],
        ["recipe=none"],
        ["recipe=none", "robot=acrobot"],
        ["recipe=none", "env=icra2025_var4", "logger=csv", "collector=multi_sync"],
        ["env=icra2025_trig", "robot=acrobot"],
        ["env.reset_std=[6.0,6.0,2.0,2.0]", "algo.entropy_lmbda=null", "env.max_episode_steps=1000"],
        ["+experiment=acrobot_one_run"],
        ["robot=acrobot", "recipe=acrobot_one_run_no_bonus"],
        ["+experiment=pendubot_one_run"],
        ["+experiment=acrobot_one_run_uptime_bonus"],
        [
            "+experiment=acrobot_one_run_uptime_bonus",  # the bonus from the recipe's end instead, as its header says
            "env.reward.uptime_bonus.at=[40_000_000]",
            "algo.total_frames=52_000_000",
        ],
        ["recipe=none", "algo.lr={kind:cosine,start:5e-4,end:5e-5}", "collector=multi_sync"],  # not an env value
        ["~algo.lr", "+algo.lr={kind:cosine,start:5e-4,end:5e-5}"],  # a recipe's schedule replaced by another kind
    ],
)
def test_presets_compose_and_validate(overrides):
    validate_config(compose_config(overrides))


@pytest.mark.parametrize(
    ("preset", "robot", "final"),
    [
        (
            "acrobot_one_run",
            "acrobot",
            {"algo.tau": 0.1, "algo.lr": 5e-5, "env.p_trunc": 0.01, "env.reward.uptime_bonus": 1.0},
        ),
        (
            "pendubot_one_run",
            "pendubot",
            {
                "algo.tau": 0.5,
                "algo.lr": 5e-5,
                "env.p_trunc": 0.02,
                "env.reward.uptime_bonus": 1.0,
                "env.reward.alpha": 1e-4,
            },
        ),
    ],
)
def test_one_run_presets_end_where_the_shipped_chain_did(preset, robot, final):
    """A one-run preset starts from Table I and its schedules end at the values of the chain's shipped policy (its
    last step's config, recorded in the shipped file; the pendubot's lr goes on to its last branch's 5e-5). The
    shipped acrobot is one run of the acrobot recipe (the bonus from 40M instead of 30M)."""
    cfg = compose_config([f"+experiment={preset}"])
    assert (cfg.robot.name, cfg.env.encoding, cfg.algo.total_frames) == (robot, "trig", 40_000_000)
    assert cfg.algo.target_kl == 0.02  # seed 0 of each collapsed without the KL early stop
    assert cfg.checkpoint.keep is True  # kept/<frames>.pt, for recipes/select_checkpoint.py
    schedules = RunSchedules.from_config(cfg)
    start, end = schedules.values(0), schedules.values(cfg.algo.total_frames - 8192)
    assert (start["algo.tau"], start["algo.lr"], start["env.p_trunc"]) == (1.5, 5e-4, 0.005)
    assert {name: end[name] for name in final} == final
    shipped = torch.load(PRETRAINED_DIR / f"{robot}.pt", weights_only=True)
    shipped_end = RunSchedules.from_config(OmegaConf.create(shipped["training"]["config"])).values(
        shipped["training"]["frames"] - 8192
    )  # the shipped acrobot is a one-run file (schedules), the pendubot the chain's last step (constants)
    for name in final:
        if name != "algo.lr":
            assert shipped_end[name] == final[name], name


def test_the_acrobot_recipe_is_the_no_bonus_recipe_with_the_bonus_from_30m():
    """The default acrobot recipe changes one thing of ``recipe=acrobot_one_run_no_bonus`` (the default before it):
    b = 0 → 1 at 30M frames (and the run name), so a run of that recipe resumed before 30M continues as this one from
    scratch. ``+experiment=acrobot_one_run_uptime_bonus``, the name of its first runs, is this recipe."""
    recipe = compose_config(["robot=acrobot"])
    base = OmegaConf.to_container(compose_config(["robot=acrobot", "recipe=acrobot_one_run_no_bonus"]), resolve=True)
    bonus = OmegaConf.to_container(recipe, resolve=True)
    assert bonus["env"]["reward"].pop("uptime_bonus") == {"kind": "steps", "values": [0.0, 1.0], "at": [30_000_000]}
    assert base["env"]["reward"].pop("uptime_bonus") == 0.0
    names = (base.pop("run_name"), bonus.pop("run_name"))
    assert names == ("acrobot_one_run_no_bonus_seed0", "acrobot_one_run_seed0")
    assert bonus == base
    schedules = RunSchedules.from_config(recipe)
    assert [schedules.values(f)["env.reward.uptime_bonus"] for f in (0, 29_999_999, 30_000_000)] == [0.0, 0.0, 1.0]
    for preset in ("acrobot_one_run", "acrobot_one_run_uptime_bonus"):
        same = OmegaConf.to_container(compose_config([f"+experiment={preset}"]), resolve=True)
        ours = OmegaConf.to_container(recipe, resolve=True)
        assert (same.pop("run_name"), ours.pop("run_name")) == (f"{preset}_seed0", "acrobot_one_run_seed0")
        assert same == ours, preset


@pytest.mark.parametrize(
    ("name", "command"),
    [
        # pretrained:acrobot-hardware (docs/hardware_stage.md)
        (
            "acrobot-hardware",
            [
                "+experiment=acrobot_hardware_late_limit_randomized",
                "seed=0",
                "device.num_threads=2",
                "env.compile_dynamics=true",
            ],
        ),
        # pretrained:acrobot, the bonus from 40M (docs/training.md, "The uptime bonus for the acrobot")
        (
            "acrobot",
            [
                "+experiment=acrobot_one_run_uptime_bonus",
                "env.reward.uptime_bonus.at=[40_000_000]",
                "algo.total_frames=52_000_000",
                "seed=2",
                "device.num_threads=1",
            ],
        ),
    ],
)
def test_the_shipped_one_command_policies_record_their_command(name, command):
    """``pretrained:<name>`` is one run of one documented command: its recorded config is that command's, but for
    where the run resumed from, and no ``init_from`` chain led to it."""
    shipped = torch.load(PRETRAINED_DIR / f"{name}.pt", weights_only=True)
    recorded = OmegaConf.create(shipped["training"]["config"])
    assert shipped["training"]["started_from"] == []
    recorded.resume = None
    assert OmegaConf.to_container(recorded, resolve=True) == OmegaConf.to_container(
        compose_config(command), resolve=True
    )


def test_the_default_recipe_is_the_robots_one_run_and_the_presets_start_from_the_groups():
    """``python recipes/train.py`` is the pendubot's one-run recipe, ``robot=acrobot`` the acrobot's (the
    ``+experiment=<robot>_one_run`` presets are the same configs); every other preset starts from the config groups
    (``recipe=none``), as before the one-run recipe became the default."""
    as_dict = OmegaConf.to_container
    for robot, overrides in (("pendubot", []), ("acrobot", ["robot=acrobot"])):
        default = compose_config(overrides)
        assert as_dict(default) == as_dict(compose_config([f"+experiment={robot}_one_run"]))
        assert (default.run_name, default.env.name, default.algo.total_frames) == (
            f"{robot}_one_run_seed0",
            "icra2025_trig",
            40_000_000,
        )
        assert as_dict(compose_config([*overrides, "recipe=none"])) != as_dict(default)
    for preset in (
        "smoke",
        "iros2024",
        "acrobot_hardware",
        "pendubot_hardware",
        "acrobot_hardware_randomized",
        "acrobot_hardware_randomized_28m",
        "acrobot_hardware_late_limit",
        "acrobot_hardware_late_limit_randomized",
    ):
        composed = compose_config([f"+experiment={preset}"])
        assert as_dict(composed) == as_dict(compose_config([f"+experiment={preset}", "recipe=none"])), preset
        assert composed.algo.target_kl is None, preset  # no one-run setting leaks into it


def test_trig_env_changes_only_the_encoding():
    report, trig = (
        OmegaConf.to_container(compose_config(["recipe=none", *o])["env"]) for o in ([], ["env=icra2025_trig"])
    )
    changed = {k for k in report if report[k] != trig[k]}
    assert changed == {"name", "encoding"} and trig["encoding"] == "trig"


def test_iros2024_preset_follows_the_released_checkpoints():
    cfg = compose_config(["+experiment=iros2024"])
    assert (cfg.algo.tau, cfg.algo.entropy_lmbda, cfg.algo.log_std_init) == (1.0, None, -1.0)
    assert (list(cfg.env.reward.q), cfg.env.reward.r, cfg.env.p_trunc, cfg.env.max_episode_steps) == (
        [50, 50, 4, 2],
        1.0,
        0.001,
        1000,
    )


@pytest.mark.parametrize(
    ("override", "field"),
    [
        ("algo.lr=-0.001", "algo.lr"),
        ("algo.lmbda=1.5", "algo.lmbda"),
        ("algo.clip_epsilon=0", "algo.clip_epsilon"),
        ("algo.minibatch_size=100000", "algo.minibatch_size"),
        ("algo.total_frames=100", "algo.total_frames"),
        ("algo.policy_hidden_sizes=[]", "algo.policy_hidden_sizes"),
        ("algo.activation=gelu", "algo.activation"),
        ("env.p_trunc=1.0", "env.p_trunc"),
        ("env.reward.q=[1,2,3]", "env.reward.q"),
        ("env.reward.uptime_bonus=-1", "env.reward.uptime_bonus"),
        ("env.reward.uptime_height=1.0", "env.reward.uptime_height"),
        ("env.encoding=polar", "env.encoding"),
        ("env.compile_dynamics=3", "env.compile_dynamics"),
        ("env.reset_std=-1", "env.reset_std"),
        ("robot.name=cartpole", "robot.name"),
        ("collector.num_workers=3", "collector.num_workers"),
        ("device.name=tpu", "device.name"),
        ("eval.seeds=[]", "eval.seeds"),
        ("logger.mode=dryrun", "logger.mode"),
        ("resume=/no/such/checkpoint.pt", "resume"),
        ("algo.lr={kind:exponential,start:1e-3,end:1e-4}", "algo.lr.kind"),
        ("algo.lr={kind:cosine,start:5e-4,end:-5e-5}", "algo.lr.end"),
        ("algo.tau={kind:linear,start:1.5,end:-0.1}", "algo.tau.end"),
        ("algo.tau={kind:steps,values:[1.5,0.5,0.1],at:[2000000,1000000]}", "algo.tau.at"),
        ("algo.tau={kind:linear,start:1.5}", "algo.tau"),
        ("env.p_trunc={kind:steps,values:[0.005,1.0],at:[1000000]}", "env.p_trunc.values[1]"),
        ("env.reward.alpha={kind:linear,start:1e-3,end:1e-4,until:0}", "env.reward.alpha.until"),
        ("env.reward.uptime_bonus={kind:linear,start:0.0,end:1.0,speed:2}", "env.reward.uptime_bonus"),
    ],
)
def test_bad_values_fail_at_start_up_naming_the_field(override, field):
    overrides = ["collector=multi_sync", override] if field == "collector.num_workers" else [override]
    cfg = compose_config(["recipe=none", *overrides])  # on the groups' plain values (a recipe's are schedules)
    with pytest.raises(ConfigError, match=rf"(?m)^  {re.escape(field)}: .*(got|must)"):
        validate_config(cfg)


def test_schedules_of_env_values_are_refused_where_the_envs_live_in_workers():
    cfg = compose_config(["recipe=none", "collector=multi_sync", "env.p_trunc={kind:linear,start:0.005,end:0.02}"])
    with pytest.raises(ConfigError, match=r"(?m)^  env\.p_trunc: must be constant with collector=multi_sync"):
        validate_config(cfg)
    validate_config(compose_config(["recipe=none", "collector=multi_sync", "env.p_trunc={kind:constant,value:0.01}"]))
    late_limit = "env.position_limit.limit={kind:steps,values:[inf,11.0],at:[100]}"  # a bound that switches on
    with pytest.raises(ConfigError, match=r"(?m)^  env\.position_limit\.limit: must be constant with collector=multi"):
        validate_config(compose_config(["recipe=none", "collector=multi_sync", late_limit]))


def test_every_bad_field_is_reported_at_once():
    cfg = compose_config(["algo.lr=0", "env.dt=-0.01", "eval.interval_frames=-5"])
    with pytest.raises(ConfigError) as info:
        validate_config(cfg)
    assert [line.split(":")[0].strip() for line in str(info.value).splitlines()[1:]] == [
        "algo.lr",
        "env.dt",
        "eval.interval_frames",
    ]


def test_the_recipe_script_re_exports_the_loop():
    """Code that loaded ``train`` from ``recipes/train.py`` (before the loop moved to the package) still gets it."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("areapo_train_recipe", PROJECT_ROOT / "recipes" / "train.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.train is train and script.TrainResult is loop.TrainResult


def test_logger_mode_is_the_wandb_runs_mode(tmp_path):
    from areapo_torchrl.training.builders import make_logger

    for mode in ("disabled", "offline"):
        logger = make_logger(compose_config(["logger=wandb", f"logger.mode={mode}"]), tmp_path / mode)
        assert logger.experiment.settings.mode == mode
        logger.log_metrics({"train/frames": 1.0}, step=1)
        logger.experiment.finish()
    assert not list((tmp_path / "disabled").rglob("*run-*"))
    assert len(list((tmp_path / "offline" / "wandb").glob("offline-run-*"))) == 1


def test_train_refuses_a_bad_config_before_building_anything(tmp_path):
    with pytest.raises(ConfigError, match=r"algo\.epochs"):
        train(compose_config([*TINY, "algo.epochs=0"]), run_dir=tmp_path)
    assert not (tmp_path / "checkpoints").exists()


# ----------------------------------------------------------------------------------------------- runs
@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory):
    """An uninterrupted 4-iteration run, its 2-iteration prefix, and the prefix resumed to 4 iterations."""
    root = tmp_path_factory.mktemp("runs")
    full = train(compose_config([*TINY, "logger=csv"]), run_dir=root / "full")
    half = train(compose_config([*TINY, "algo.total_frames=512"]), run_dir=root / "half")
    resumed = train(compose_config([*TINY, f"resume={half.last_checkpoint}"]), run_dir=root / "resumed")
    return full, half, resumed


def test_resumed_run_matches_the_uninterrupted_one(tiny_runs):
    full, half, resumed = tiny_runs
    assert (half.frames, resumed.frames, full.frames) == (512, 1024, 1024)
    a, b = _state(full.last_checkpoint), _state(resumed.last_checkpoint)
    for part in ("actor", "critic", "estimator", "obs_norm"):
        _assert_same_tensors(a[part], b[part])
    assert [h["train/reward"] for h in resumed.history] == [h["train/reward"] for h in full.history[2:]]
    assert a["estimator"]["gain_trace"] > 0  # the gains did move


def test_csv_logger_writes_one_file_per_metric(tiny_runs):
    full = tiny_runs[0]
    scalars = full.run_dir / "csv" / "scalars"
    rows = (scalars / "train" / "loss_objective.csv").read_text().splitlines()
    assert [int(r.split(",")[0]) for r in rows] == [256, 512, 768, 1024]  # step = frames
    assert (scalars / "eval" / "score.csv").is_file()
    assert "gain_step_size" in next((full.run_dir / "csv" / "texts").rglob("*")).read_text()
    # the phases' wall times: the estimator's is part of the update's
    for h in full.history:
        assert 0 < h["train/time_estimate_s"] < h["train/time_update_s"] and h["train/time_collect_s"] > 0
    assert (scalars / "train" / "time_estimate_s.csv").is_file()


def _csv_header(run_dir: Path) -> list[str]:
    return (run_dir / EVALUATIONS_CSV).read_text().splitlines()[0].split(",")


def test_evaluations_csv_has_a_row_per_evaluation(tiny_runs):
    full, half, resumed = tiny_runs
    assert _csv_header(full.run_dir) == ["frames", "iteration", "wall_time_s", "score", "mean_reward"]
    rows = read_evaluation_log(full.run_dir)
    evaluations = [h for h in full.history if "eval/score" in h]
    assert [r["frames"] for r in rows] == [h["train/frames"] for h in evaluations] == [512, 1024]
    assert [r["iteration"] for r in rows] == [2, 4]
    assert [r["score"] for r in rows] == [h["eval/score"] for h in evaluations]  # exact: floats round-trip
    assert [r["mean_reward"] for r in rows] == [h["eval/mean_reward"] for h in evaluations]
    assert 0 < rows[0]["wall_time_s"] < rows[1]["wall_time_s"]
    # a run resumed into a new run dir starts its log with the curve it continues (the first run's rows up to the
    # checkpoint's frames), then logs its own, its wall time continuing from the checkpoint's
    half_rows, resumed_rows = read_evaluation_log(half.run_dir), read_evaluation_log(resumed.run_dir)
    assert [r["frames"] for r in half_rows] == [512] and [r["frames"] for r in resumed_rows] == [512, 1024]
    assert resumed_rows[0] == half_rows[0]
    assert resumed_rows[1]["wall_time_s"] > _state(half.last_checkpoint)["wall_time_s"] > 0


def test_a_run_resumed_in_its_own_dir_copies_no_row_and_one_resumed_elsewhere_each_row_once(tiny_runs, tmp_path):
    half = tiny_runs[1]
    own = tmp_path / "own"
    shutil.copytree(half.run_dir, own)
    train(compose_config([*TINY, f"resume={own / 'checkpoints' / 'last.pt'}"]), run_dir=own)
    assert [r["frames"] for r in read_evaluation_log(own)] == [512, 1024]  # its own rows, none copied
    # resumed again, into a new dir: that run's two rows once, then its own (the truncation: test_learning_curve)
    longer = train(
        compose_config([*TINY, "algo.total_frames=1280", f"resume={own / 'checkpoints' / 'last.pt'}"]),
        run_dir=tmp_path / "longer",
    )
    assert [r["frames"] for r in read_evaluation_log(longer.run_dir)] == [512, 1024, 1280]
    # evaluated otherwise than the checkpoint's run (resume may change eval.*): its own rows only, other columns
    steps = compose_config(
        [
            *TINY,
            "algo.total_frames=1280",
            "eval.kind=realai",
            "eval.duration=0.5",
            f"resume={own / 'checkpoints' / 'last.pt'}",
        ]
    )
    other = train(steps, run_dir=tmp_path / "other")
    rows = read_evaluation_log(other.run_dir)
    assert [r["frames"] for r in rows] == [1280] and "uptime" in rows[0]
    # a source log that lacks a run column (damaged, or hand-made) is not inherited, and the resume still runs
    (own / EVALUATIONS_CSV).write_text("frames,score,mean_reward\n512,0.1,0.2\n1024,0.3,0.4\n")
    damaged = train(
        compose_config([*TINY, "algo.total_frames=1280", f"resume={own / 'checkpoints' / 'last.pt'}"]),
        run_dir=tmp_path / "damaged",
    )
    assert [r["frames"] for r in read_evaluation_log(damaged.run_dir)] == [1280]


def test_a_resumed_run_shows_its_last_logged_score_until_it_evaluates(tiny_runs, tmp_path):
    """The progress bar's score (``TrainResult.last_score``) of a run resumed to 768 frames without an evaluation of
    its own: the score logged at 512 frames, in the checkpoint's run dir or a new one; none when it evaluates
    otherwise."""
    half = tiny_runs[1]
    logged = read_evaluation_log(half.run_dir)[-1]["score"]
    no_evaluation = [*TINY, "algo.total_frames=768", "eval.at_end=false", f"resume={half.last_checkpoint}"]
    elsewhere = train(compose_config(no_evaluation), run_dir=tmp_path / "elsewhere")
    assert elsewhere.frames == 768 and elsewhere.last_score == logged
    own = tmp_path / "own"
    shutil.copytree(half.run_dir, own)
    in_own_dir = [*no_evaluation[:-1], f"resume={own / 'checkpoints' / 'last.pt'}"]
    assert train(compose_config(in_own_dir), run_dir=own).last_score == logged
    otherwise = train(compose_config([*no_evaluation, "eval.kind=realai"]), run_dir=tmp_path / "otherwise")
    assert otherwise.last_score is None


def test_same_seed_gives_the_same_run_and_another_seed_does_not(tiny_runs, tmp_path):
    full = tiny_runs[0]
    again = train(compose_config(TINY), run_dir=tmp_path / "again")
    other = train(compose_config([*TINY, "seed=1"]), run_dir=tmp_path / "other")
    assert _without_timing(again.history) == _without_timing(full.history)
    _assert_same_tensors(_state(again.last_checkpoint)["actor"], _state(full.last_checkpoint)["actor"])
    assert other.history[-1]["train/reward"] != full.history[-1]["train/reward"]


def test_resume_with_a_different_config_is_refused(tiny_runs, tmp_path):
    half = tiny_runs[1]
    cfg = compose_config([*TINY, "algo.lmbda=0.5", "env.reset_std=2.0", f"resume={half.last_checkpoint}"])
    with pytest.raises(
        CheckpointError,
        match=r"(?s)config differs.*algo\.lmbda: 0\.8 in the checkpoint, 0\.5 now"
        r".*env\.reset_std",
    ):
        train(cfg, run_dir=tmp_path)
    done = compose_config([*TINY, "algo.total_frames=512", f"resume={half.last_checkpoint}"])
    with pytest.raises(CheckpointError, match=r"raise algo\.total_frames"):
        train(done, run_dir=tmp_path)


def test_a_resumed_run_may_extend_its_lr_and_tau_schedules_past_its_frames(tiny_runs, tmp_path):
    """Resuming the 512-frame run (constant lr, τ 1.5) with schedules that change only from frame 512 on gives,
    batch for batch, the run that those schedules give from scratch; a change before 512 is refused up front."""
    half = tiny_runs[1]
    lr = float(load_checkpoint(half.last_checkpoint)["config"]["algo"]["lr"])
    lr_steps = f"algo.lr={{kind:steps,values:[{lr},{lr / 10}],at:[768]}}"
    extended = [*TINY, lr_steps, "algo.tau={kind:cosine,start:1.5,end:0.5,begin:512}"]
    straight = train(compose_config(extended), run_dir=tmp_path / "straight")
    resumed = train(compose_config([*extended, f"resume={half.last_checkpoint}"]), run_dir=tmp_path / "resumed")
    assert _without_timing(resumed.history) == _without_timing(straight.history[2:])
    assert [h["train/lr"] for h in straight.history] == [lr, lr, lr, lr / 10]
    assert [h["train/tau"] for h in straight.history] == [1.5, 1.5, 1.5, 1.0]
    a, b = _state(straight.last_checkpoint), _state(resumed.last_checkpoint)
    for part in ("actor", "critic", "estimator", "obs_norm"):
        _assert_same_tensors(a[part], b[part])
    assert b["schedules"]["algo.lr"]["kind"] == "steps"  # the resumed checkpoint records the extended schedule

    early_steps = f"algo.lr={{kind:steps,values:[{lr},{lr / 10}],at:[256]}}"
    early = compose_config([*TINY, early_steps, f"resume={half.last_checkpoint}"])
    with pytest.raises(CheckpointError, match=r"(?s)cannot resume with algo\.lr.*at frame 256.*512 frames"):
        train(early, run_dir=tmp_path / "early")
    assert not (tmp_path / "early" / "checkpoints").exists()  # refused before anything ran
    with pytest.raises(CheckpointError, match=r"algo\.tau.*at frame 0"):
        train(compose_config([*TINY, "algo.tau=0.5", f"resume={half.last_checkpoint}"]), run_dir=tmp_path / "tau")


def test_a_resumed_run_may_extend_its_reward_schedules_too(tiny_runs, tmp_path):
    """The 512-frame run (no uptime bonus, so no UptimeBonus transform; constant α) resumed with a bonus and an α
    that switch at frame 768 is the run those schedules give from scratch, batch for batch."""
    half = tiny_runs[1]
    alpha = float(load_checkpoint(half.last_checkpoint)["config"]["env"]["reward"]["alpha"])
    shaped = [
        *TINY,
        "env.reward.uptime_bonus={kind:steps,values:[0.0,1.0],at:[768]}",
        f"env.reward.alpha={{kind:steps,values:[{alpha},{alpha / 10}],at:[768]}}",
    ]
    straight = train(compose_config(shaped), run_dir=tmp_path / "straight")
    resumed = train(compose_config([*shaped, f"resume={half.last_checkpoint}"]), run_dir=tmp_path / "resumed")
    assert _without_timing(resumed.history) == _without_timing(straight.history[2:])
    assert [h["env/uptime_bonus"] for h in straight.history] == [0.0, 0.0, 0.0, 1.0]
    assert straight.history[:2] != [] and _without_timing(straight.history[:2]) == _without_timing(half.history)
    a, b = _state(straight.last_checkpoint), _state(resumed.last_checkpoint)
    for part in ("actor", "critic", "estimator", "obs_norm"):
        _assert_same_tensors(a[part], b[part])
    early = compose_config([*TINY, "env.reward.uptime_bonus=1.0", f"resume={half.last_checkpoint}"])
    with pytest.raises(CheckpointError, match=r"env\.reward\.uptime_bonus.*at frame 0"):
        train(early, run_dir=tmp_path / "early")


def test_a_resumed_run_may_switch_a_position_limit_on_after_its_frames(tiny_runs, tmp_path):
    """The 512-frame run (no position limit), as a checkpoint written before the limits were scheduled, resumed with
    a limit and a penalty that switch on at frame 768: batch for batch the run those schedules give from scratch."""
    state = load_checkpoint(tiny_runs[1].last_checkpoint)
    state["schedules"] = {name: s for name, s in state["schedules"].items() if "_limit." not in name}
    old = tmp_path / "old.pt"
    torch.save(state, old)
    late = [
        *TINY,
        "env.position_limit.limit={kind:steps,values:[inf,3.2],at:[768]}",
        "env.position_limit.penalty={kind:steps,values:[0.0,10.0],at:[768]}",
    ]
    straight = train(compose_config(late), run_dir=tmp_path / "straight")
    resumed = train(compose_config([*late, f"resume={old}"]), run_dir=tmp_path / "resumed")
    assert _without_timing(resumed.history) == _without_timing(straight.history[2:])
    assert _without_timing(straight.history[:2]) == _without_timing(tiny_runs[1].history)
    assert [h["env/position_limit"] for h in straight.history] == [math.inf] * 3 + [3.2]
    a, b = _state(straight.last_checkpoint), _state(resumed.last_checkpoint)
    for part in ("actor", "critic", "estimator", "obs_norm"):
        _assert_same_tensors(a[part], b[part])
    assert b["schedules"]["env.position_limit.limit"] == {"kind": "steps", "values": [math.inf, 3.2], "at": [768]}
    on_at_once = compose_config([*TINY, "env.position_limit.limit=3.2", f"resume={old}"])
    with pytest.raises(CheckpointError, match=r"env\.position_limit\.limit .*gives 3\.2 at frame 0.*used inf"):
        train(on_at_once, run_dir=tmp_path / "at_once")


def test_a_checkpoint_older_than_a_config_field_resumes_as_if_it_had_its_default(tiny_runs, tmp_path):
    state = load_checkpoint(tiny_runs[1].last_checkpoint)
    for field in ("uptime_bonus", "uptime_height"):  # fields added after the first checkpoints were written
        del state["config"]["env"]["reward"][field]
    old = tmp_path / "old.pt"
    torch.save(state, old)
    assert train(compose_config([*TINY, f"resume={old}"]), run_dir=tmp_path / "resumed").frames == 1024
    shaped = compose_config([*TINY, "env.reward.uptime_bonus=1.0", f"resume={old}"])
    with pytest.raises(CheckpointError, match=r"env\.reward\.uptime_bonus .*gives 1\.0 at frame 0.*used 0\.0"):
        train(shaped, run_dir=tmp_path / "shaped")


def test_a_checkpoint_with_renamed_config_keys_resumes_and_fine_tunes_under_the_new_names(tiny_runs, tmp_path):
    from areapo_torchrl.checkpoint import RENAMED_CONFIG_KEYS, migrate_config

    state = torch.load(tiny_runs[1].last_checkpoint, map_location="cpu", weights_only=True)
    for old, new in RENAMED_CONFIG_KEYS.items():  # write it as a checkpoint from before the renames
        (section, old_leaf), new_leaf = old.split("."), new.split(".")[1]
        state["config"][section][old_leaf] = state["config"][section].pop(new_leaf)
    old = tmp_path / "old.pt"
    torch.save(state, old)
    assert (
        load_checkpoint(old)["config"]
        == migrate_config(state["config"])
        == _state(tiny_runs[1].last_checkpoint)["config"]
    )
    assert train(compose_config([*TINY, f"resume={old}"]), run_dir=tmp_path / "resumed").frames == 1024
    tuned = compose_config([*TINY, "algo.total_frames=768", f"init_from={old}"])
    assert train(tuned, run_dir=tmp_path / "tuned").frames == 768
    changed = compose_config([*TINY, "algo.entropy_critic_coeff=0.25", f"resume={old}"])
    with pytest.raises(CheckpointError, match=r"algo\.entropy_critic_coeff: 0\.5 in the checkpoint, 0\.25 now"):
        train(changed, run_dir=tmp_path / "changed")
    state["config"]["algo"]["entropy_critic_coeff"] = 0.25  # both names, two values: which one ran is unknown
    with pytest.raises(CheckpointError, match=r"algo\.c2=0\.5 and its new name algo\.entropy_critic_coeff=0\.25"):
        migrate_config(state["config"])


def test_fine_tuning_starts_from_the_learner_under_a_new_config(tiny_runs, tmp_path):
    half = tiny_runs[1]
    start = load_checkpoint(half.last_checkpoint)
    overrides = [*TINY, "env.p_trunc=0.01", "algo.lr=1e-4", "algo.total_frames=768"]
    overrides.append(f"init_from={half.last_checkpoint}")
    tuned = train(compose_config(overrides), run_dir=tmp_path / "tuned")
    state = load_checkpoint(tuned.last_checkpoint)
    assert (state["frames"], state["iteration"]) == (768, 3)  # counts on from the checkpoint's 512 frames
    assert state["wall_time_s"] > start["wall_time_s"]
    assert state["config"]["env"]["p_trunc"] == 0.01 and state["optimizer"]["param_groups"][0]["lr"] == 1e-4
    # the learner went on from the checkpoint: Adam's step count and the observation count continue
    step = next(iter(state["optimizer"]["state"].values()))["step"]
    start_step = next(iter(start["optimizer"]["state"].values()))["step"]
    assert float(step) > float(start_step) and state["obs_norm"]["count"] > start["obs_norm"]["count"]
    fresh = train(compose_config([*TINY, "env.p_trunc=0.01", "algo.total_frames=256"]), run_dir=tmp_path / "f")
    fresh_step = next(iter(load_checkpoint(fresh.last_checkpoint)["optimizer"]["state"].values()))["step"]
    assert float(step) - float(start_step) == float(fresh_step)  # one iteration's updates, as a fresh run's
    resumed = train(
        compose_config([*overrides[:-1], "algo.total_frames=1024", f"resume={tuned.last_checkpoint}"]),
        run_dir=tmp_path / "resumed",
    )
    assert resumed.frames == 1024


def test_checkpoints_and_shipped_files_record_the_fine_tunes_they_continue(tiny_runs, tmp_path):
    """``started_from``: none for a run from scratch; a fine-tune adds its start file; resume keeps it; an exported
    file carries it, so a fine-tune of a shipped file records the whole chain."""
    half = tiny_runs[1]
    for run in tiny_runs:
        assert load_checkpoint(run.last_checkpoint)["started_from"] == []  # from scratch, resumed or not
    first = compose_config([*TINY, "algo.total_frames=768", f"init_from={half.last_checkpoint}"])
    tuned = train(first, run_dir=tmp_path / "tuned")
    (entry,) = load_checkpoint(tuned.last_checkpoint)["started_from"]
    assert (entry["init_from"], entry["frames"]) == (str(half.last_checkpoint), 512)
    assert entry["config"] == load_checkpoint(half.last_checkpoint)["config"]
    again = compose_config([*TINY, "algo.total_frames=1024", f"resume={tuned.last_checkpoint}"])
    longer = train(again, run_dir=tmp_path / "tuned")
    assert load_checkpoint(longer.last_checkpoint)["started_from"] == [entry]  # a resume adds nothing
    shipped = export_policy(longer.last_checkpoint, tmp_path / "tuned.pt")
    assert torch.load(shipped, weights_only=True)["training"]["started_from"] == [entry]
    second = train(
        compose_config([*TINY, "algo.total_frames=1280", f"init_from={shipped}"]), run_dir=tmp_path / "second"
    )
    chain = load_checkpoint(second.last_checkpoint)["started_from"]
    assert [(e["init_from"], e["frames"]) for e in chain] == [(str(half.last_checkpoint), 512), (str(shipped), 1024)]
    assert chain[1]["config"]["init_from"] is None  # the resumed fine-tune's own config, as recorded in its file


def test_fine_tuning_refuses_mismatched_networks_and_resume_together(tiny_runs, tmp_path):
    half = tiny_runs[1]
    wide = compose_config([*TINY, "algo.policy_hidden_sizes=[16,16]", f"init_from={half.last_checkpoint}"])
    with pytest.raises(CheckpointError, match=r"cannot warm-start from .*last\.pt: its networks"):
        train(wide, run_dir=tmp_path / "wide")
    both = compose_config([*TINY, f"init_from={half.last_checkpoint}", f"resume={half.last_checkpoint}"])
    with pytest.raises(ConfigError, match=r"give one of them"):
        train(both, run_dir=tmp_path / "both")


def test_checkpoint_holds_the_training_state_and_a_deployable_bundle(tiny_runs):
    full = tiny_runs[0]
    state = load_checkpoint(full.last_checkpoint)
    assert state["frames"] == 1024 and state["iteration"] == 4
    assert state["config"]["algo"]["num_envs"] == 8
    assert set(state["rng"]["global"]) >= {"torch", "numpy", "python"}
    assert "env.base_env.generator" in state["rng"]["env"]
    assert state["collector"]["carrier"]["state"].shape == (8, 4)
    assert float(state["estimator"]["gain_trace"]) == pytest.approx(1 - 0.99**4)  # o after 4 batches
    bundle = state["policy"]
    assert (bundle["robot"], bundle["encoding"], bundle["max_velocity"], bundle["max_torque"]) == (
        "pendubot",
        "realaigym",
        30.0,
        6.0,
    )
    torch.testing.assert_close(bundle["obs_norm"]["mean"], state["obs_norm"]["mean"])
    net = PolicyNetwork(**bundle["network"])
    net.load_state_dict(bundle["state_dict"])
    actor_weights = {k.split("module.0.module.")[-1]: v for k, v in state["actor"].items()}
    torch.testing.assert_close(net.state_dict()["mean.weight"], actor_weights["mean.weight"])
    best = load_checkpoint(full.best_checkpoint)
    assert best["best_score"] == full.best_score == max(h["eval/score"] for h in full.history if "eval/score" in h)


def test_export_recipe_ships_a_small_policy_file_that_deploys(tiny_runs, tmp_path, load_script, capsys):
    """`python recipes/export_policy.py CKPT --robot pendubot --output F --seeds 1`: measured, small, loadable."""
    full = tiny_runs[0]
    output = tmp_path / "pendubot.pt"
    recipe = PROJECT_ROOT / "recipes" / "export_policy.py"
    checkpoint = str(full.last_checkpoint)
    command = [sys.executable, str(recipe), checkpoint, "--robot", "pendubot", "--output", str(output)]
    proc = subprocess.run(  # the command line once; the other cases call the recipe's main in-process
        [*command, "--seeds", "1", "--threads", "1"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    shipped = torch.load(output, weights_only=True)
    assert shipped["training"]["frames"] == 1024 and shipped["evaluation"]["seeds"] == [0]
    assert output.stat().st_size < os.path.getsize(full.last_checkpoint) / 2
    assert f"RealAI {shipped['evaluation']['mean_score']:.3f}" in proc.stdout
    assert isinstance(load_controller(str(output), "pendubot"), PolicyController)

    main = load_script(recipe, "export_policy_recipe").main
    capsys.readouterr()
    assert main([checkpoint, "--robot", "acrobot", "--output", str(tmp_path / "a.pt")]) == 2
    assert "pendubot policy" in capsys.readouterr().err and not (tmp_path / "a.pt").exists()
    hardware = tmp_path / "pendubot-hardware.pt"
    args = [checkpoint, "--robot", "pendubot", "--output", str(hardware), "--seeds", "1", "--protocol", "hardware_2025"]
    assert main([*args, "--threads", "1"]) == 0
    assert torch.load(hardware, weights_only=True)["evaluation"]["protocol"] == "hardware_2025"
    assert "(hardware_2025)" in capsys.readouterr().out
    assert main([checkpoint, "--robot", "pendubot", "--name", "../escape", "--seeds", "0"]) == 2
    assert "'../escape'" in capsys.readouterr().err


def test_smoke_experiment_runs_from_the_command_line(tmp_path):
    """`python recipes/train.py +experiment=smoke`: offline wandb run, metrics, checkpoints that evaluate."""
    run_dir = tmp_path / "smoke"
    env = {**os.environ, "WANDB_MODE": "offline", "WANDB_SILENT": "true"}
    proc = subprocess.run(
        [
            sys.executable,
            "recipes/train.py",
            "+experiment=smoke",
            "algo.total_frames=2048",
            "eval.interval_frames=1024",
            "eval.seeds=[0]",
            "progress_bar=false",
            f"hydra.run.dir={run_dir}",
        ],
        cwd=PROJECT_ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = list((run_dir / "wandb").glob("offline-run-*/run-*.wandb"))
    assert len(runs) == 1
    record = runs[0].read_bytes()
    for metric in (
        "train/loss_objective",
        "train/loss_critic",
        "train/loss_entropy_critic",
        "train/reward_gain",
        "train/entropy_gain",
        "train/kl_approx",
        "train/clip_fraction",
        "train/explained_variance",
        "train/frames_per_s",
        "eval/score",
        "gain_step_size",
    ):  # the last one: the logged config
        assert metric.encode() in record, metric
    assert (run_dir / ".hydra" / "config.yaml").is_file()
    assert _csv_header(run_dir) == [
        "frames",
        "iteration",
        "wall_time_s",
        "score",
        "uptime",
        "n_swingups",
        "forced_position",
        "forced_velocity",
    ]
    assert [r["frames"] for r in read_evaluation_log(run_dir)] == [1024, 2048]
    for name in ("last.pt", "best.pt"):
        state = load_checkpoint(run_dir / "checkpoints" / name)
        assert state["frames"] == 2048 or name == "best.pt"
    _evaluates(run_dir / "checkpoints" / "last.pt", tmp_path / "results.json")


def _evaluates(path: Path, output: Path) -> None:
    """The checkpoint deploys: as a controller, and in `recipes/evaluate.py policy=<path>` (a 1 s trial, in-process:
    tests/test_evaluation_recipe.py runs that recipe from the command line)."""
    controller = load_controller(str(path), "pendubot")
    torque = controller(torch.zeros(3, 4))
    assert torque.shape == (3, 2) and torch.all(torque[:, 1] == 0) and torch.all(torque.abs() <= 6.0)
    overrides = ["robot=pendubot", f"policy={path}", "duration=1.0", "plots.enabled=false", "progress=false"]
    assert run_hydra_recipe("evaluate", [*overrides, f"output={output}"]) == 0
    assert 0.0 <= json.loads(output.read_text())["mean_score"] <= 1.0


def test_multi_process_collector_trains_and_checkpoints(tmp_path):
    result = train(compose_config([*TINY, "collector=multi_sync", "algo.total_frames=512"]), run_dir=tmp_path)
    state = load_checkpoint(result.last_checkpoint)
    assert result.frames == 512 and state["collector"]["carrier"] is None
    assert state["obs_norm"]["count"] > 100  # worker 0's statistics, not the idle local env's
    assert torch.isfinite(torch.tensor([h["train/loss_critic"] for h in result.history])).all()


@pytest.mark.slow
def test_the_policy_learns(tmp_path):
    """20 iterations of 1024 frames: the mean training reward rises clearly (≈ −1.6 → −1.0 on CPU)."""
    cfg = compose_config(
        [
            "+experiment=smoke",
            "logger=none",
            "progress_bar=false",
            "eval.interval_frames=0",
            "eval.at_end=false",
            "algo.total_frames=20480",
        ]
    )
    history = train(cfg, run_dir=tmp_path).history
    rewards = [h["train/reward"] for h in history]
    first, last = sum(rewards[:4]) / 4, sum(rewards[-4:]) / 4
    assert last > first + 0.2, rewards
    assert history[-1]["train/reward_gain"] > history[4]["train/reward_gain"]


# ----------------------------------------------------------------------------------------------- schedules, signals
SCHEDULES = [
    "algo.lr={kind:cosine,start:1e-3,end:1e-4}",
    "algo.tau={kind:steps,values:[1.5,0.5],at:[512]}",
    "env.p_trunc={kind:linear,start:0.005,end:0.05}",
    "env.reward.uptime_bonus={kind:steps,values:[0.0,1.0],at:[768]}",
]


class _SignallingLogger:
    """A metrics logger that sends ``signals`` to this process when it logs ``at_frames``."""

    def __init__(self, at_frames: int, signals: list[int]) -> None:
        self.at_frames, self.signals = at_frames, signals

    def log_metrics(self, metrics: dict, step: int) -> None:
        if step == self.at_frames:
            for signum in self.signals:
                os.kill(os.getpid(), signum)


def test_sigterm_writes_last_pt_and_the_resumed_run_continues_the_schedules_exactly(tmp_path, monkeypatch):
    overrides = [*TINY, *SCHEDULES]
    straight = train(compose_config(overrides), run_dir=tmp_path / "straight")
    before = signal.getsignal(signal.SIGTERM)
    monkeypatch.setattr(loop, "make_logger", lambda cfg, run_dir: _SignallingLogger(512, [signal.SIGTERM]))
    stopped = train(compose_config(overrides), run_dir=tmp_path / "stopped")
    monkeypatch.undo()
    assert signal.getsignal(signal.SIGTERM) is before  # the handlers are put back
    assert (stopped.stopped_by, stopped.frames) == ("SIGTERM", 512)
    assert stopped.last_checkpoint == tmp_path / "stopped" / "checkpoints" / "last.pt"
    state = load_checkpoint(stopped.last_checkpoint)
    assert state["frames"] == 512 and state["schedules"]["algo.lr"]["until"] == 1024

    resumed = train(compose_config([*overrides, f"resume={stopped.last_checkpoint}"]), run_dir=tmp_path / "r")
    assert resumed.stopped_by is None and resumed.frames == 1024
    assert _without_timing(stopped.history + resumed.history) == _without_timing(straight.history)
    lr = [h["train/lr"] for h in straight.history]
    assert lr[0] == pytest.approx(1e-3) and all(b < a for a, b in itertools.pairwise(lr))  # the cosine did run
    assert [h["train/tau"] for h in straight.history] == [1.5, 1.5, 0.5, 0.5]
    assert [h["env/uptime_bonus"] for h in straight.history] == [0.0, 0.0, 0.0, 1.0]
    a, b = _state(straight.last_checkpoint), _state(resumed.last_checkpoint)
    for part in ("actor", "critic", "estimator", "obs_norm"):
        _assert_same_tensors(a[part], b[part])


def test_a_second_sigint_stops_at_once(tmp_path, monkeypatch):
    before = signal.getsignal(signal.SIGINT)
    monkeypatch.setattr(loop, "make_logger", lambda cfg, run_dir: _SignallingLogger(256, [signal.SIGINT] * 2))
    with pytest.raises(KeyboardInterrupt):
        train(compose_config(TINY), run_dir=tmp_path)
    assert signal.getsignal(signal.SIGINT) is before
    assert not (tmp_path / "checkpoints" / "last.pt").exists()


def test_ctrl_c_of_a_command_line_run_checkpoints_and_prints_the_resume_command(tmp_path):
    env = {**os.environ, "WANDB_MODE": "offline", "WANDB_SILENT": "true", "OMP_NUM_THREADS": "1"}
    run_dir = tmp_path / "run"
    overrides = [
        "+experiment=smoke",
        "logger=csv",
        "progress_bar=false",
        "eval.kind=mean_reward",
        "eval.mean_reward_steps=20",
        "eval.interval_frames=0",
        "eval.at_end=false",
        "checkpoint.interval_frames=0",
        "algo.num_envs=8",
        "algo.rollout_steps=32",
        "algo.minibatch_size=64",
        "algo.total_frames=10_000_000",
    ]
    command = [sys.executable, "recipes/train.py", *overrides, f"hydra.run.dir={run_dir}"]
    process = subprocess.Popen(command, cwd=PROJECT_ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first_iteration = run_dir / "csv" / "scalars" / "train" / "frames.csv"
    deadline = time.monotonic() + 120
    while not first_iteration.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    stderr = stderr.decode()
    assert process.returncode == 130, stderr[-3000:]
    state = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    assert 256 <= state["frames"] < 10_000_000 and state["frames"] % 256 == 0
    match = re.search(r"SIGINT: stopped at (\d+) frames; (\S+) written\. Continue with:\n  (.+)", stderr)
    assert match, stderr[-3000:]
    assert int(match.group(1)) == state["frames"] and Path(match.group(2)) == run_dir / "checkpoints" / "last.pt"
    resume = shlex.split(match.group(3))
    assert resume[:2] == ["python", "recipes/train.py"] and f"resume={run_dir / 'checkpoints' / 'last.pt'}" in resume
    assert f"hydra.run.dir={run_dir}" in resume and set(overrides) <= set(resume)

    # the printed command continues the run (here for one more iteration)
    longer = f"algo.total_frames={state['frames'] + 256}"
    more = [longer if w.startswith("algo.total_frames=") else w for w in resume]
    done = subprocess.run([sys.executable, *more[1:]], cwd=PROJECT_ROOT, env=env, capture_output=True, timeout=180)
    assert done.returncode == 0, done.stderr.decode()[-3000:]
    after = torch.load(run_dir / "checkpoints" / "last.pt", map_location="cpu", weights_only=True)
    assert after["frames"] == state["frames"] + 256


def test_checkpoint_keep_writes_one_file_per_interval(tiny_runs, tmp_path):
    """``checkpoint.keep=true``: each periodic checkpoint is also kept as ``kept/<frames>.pt`` (last.pt is
    overwritten); off by default."""
    full, _, _ = tiny_runs
    assert not (full.last_checkpoint.parent / "kept").exists()
    run = train(compose_config([*TINY, "checkpoint.interval_frames=512", "checkpoint.keep=true"]), run_dir=tmp_path)
    kept = run.last_checkpoint.parent / "kept"
    assert sorted(p.name for p in kept.iterdir()) == ["1024.pt", "512.pt"]
    assert [_state(kept / f"{n}.pt")["frames"] for n in (512, 1024)] == [512, 1024]
    _assert_same_tensors(_state(kept / "1024.pt")["actor"], _state(run.last_checkpoint)["actor"])


@pytest.mark.parametrize("bad", ["3", "yes_please"])
def test_checkpoint_keep_must_be_a_bool(bad):
    with pytest.raises(ConfigError, match=r"(?m)^  checkpoint\.keep: must be true or false"):
        validate_config(compose_config([f"checkpoint.keep={bad}"]))
