"""Scale-out on Ray (docs/distributed.md): ``collector=ray`` (training, checkpoints, resume, a dying worker), sharded
evaluation equal to the in-process one, a parallel sweep through hydra's Ray launcher, and the error without Ray.

The Ray tests share one local instance (``ray.init(num_cpus=2)``, no dashboard, no usage report) and skip where Ray
is not installed; the missing-Ray errors are tested everywhere.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra_recipe import run_hydra_recipe
from test_seed_study import TINY_REALAI
from test_train import PROJECT_ROOT, TINY, compose_config

from areapo_torchrl.checkpoint import load_checkpoint
from areapo_torchrl.evaluation import evaluate
from areapo_torchrl.training import loop

os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")

# one xdist worker runs the whole module (pytest -n ... --dist loadgroup): its tests share one Ray instance
pytestmark = pytest.mark.xdist_group("ray")

HAS_RAY = importlib.util.find_spec("ray") is not None
needs_ray = pytest.mark.skipif(not HAS_RAY, reason='ray is not installed (pip install -e ".[distributed]")')
EXTRA = r'pip install -e "\.\[distributed\]"'


@pytest.fixture(scope="module")
def ray_local():
    """One local Ray instance for the module: 2 CPUs, no dashboard, worker output kept out of the test log."""
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


# ----------------------------------------------------------------------------------------------- collector=ray
def _worker_policies(collector) -> list[dict[str, torch.Tensor]]:
    return [state["policy_state_dict"] for state in collector.state_dict()]


@needs_ray
def test_ray_collector_trains_stops_on_a_dead_worker_and_resumes(ray_local, tmp_path, monkeypatch):
    """2 Ray workers: a run checkpoints every batch; worker 1 is killed after the 512-frame checkpoint, so the run
    stops with Ray's error and last.pt stays the 512-frame one; resuming from it finishes the run, its workers
    starting from the restored observation statistics and weights."""
    overrides = [*TINY, "collector=ray", "algo.total_frames=768", "checkpoint.interval_frames=256"]
    collectors, real_make, real_save = [], loop.make_collector, loop.save_checkpoint

    def make_collector(*args, **kwargs):
        collectors.append(real_make(*args, **kwargs))
        return collectors[-1]

    def save_checkpoint(state, path):
        written = real_save(state, path)
        if Path(path).name == "last.pt" and state["frames"] == 512:
            ray_local.kill(collectors[-1].remote_collectors[1])
        return written

    monkeypatch.setattr(loop, "make_collector", make_collector)
    monkeypatch.setattr(loop, "save_checkpoint", save_checkpoint)
    with pytest.raises(ray_local.exceptions.RayActorError):
        loop.train(compose_config(overrides), run_dir=tmp_path / "run")
    last = tmp_path / "run" / "checkpoints" / "last.pt"
    state = load_checkpoint(last)
    assert (state["frames"], state["iteration"]) == (512, 2)
    assert state["collector"]["carrier"] is None  # the envs live in the workers
    assert state["obs_norm"]["count"] > 200  # worker 0's (4 envs × 32 steps × 2 batches), not the local env's
    assert state["config"]["collector"]["name"] == "ray"

    monkeypatch.undo()
    restored = {}
    real_restore = loop.restore_training_state

    def restore_training_state(checkpoint, parts):
        counters = real_restore(checkpoint, parts)
        restored["actor"] = {k: v.clone() for k, v in parts.actor.state_dict().items()}
        restored["workers"] = _worker_policies(parts.collector)
        return counters

    monkeypatch.setattr(loop, "restore_training_state", restore_training_state)
    cluster_overrides = ["collector.ray_init_config.address=auto"]  # where Ray runs may change on resume
    resumed = loop.train(
        compose_config([*overrides, *cluster_overrides, f"resume={last}"]), run_dir=tmp_path / "resumed"
    )
    assert resumed.frames == 768
    # before the first resumed batch, every worker holds the checkpoint's weights
    for worker in restored["workers"]:
        shared = set(worker) & set(restored["actor"])
        assert shared and all(torch.equal(worker[k], restored["actor"][k]) for k in shared)
    for key, value in state["actor"].items():
        torch.testing.assert_close(restored["actor"][key], value, rtol=0, atol=0)
    # worker 0 went on from the checkpoint's statistics (a fresh worker would hold one batch's, ~130)
    assert load_checkpoint(resumed.last_checkpoint)["obs_norm"]["count"] > state["obs_norm"]["count"]


# ----------------------------------------------------------------------------------------------- evaluation
@needs_ray
def test_sharded_evaluation_equals_the_in_process_one(ray_local):
    seeds = [0, 1, 2, 3, 4]
    kwargs = {"duration": 6.0, "record": [1, 4]}  # 6 s: every trial meets its first reset (3.75 s ± 1 s)
    local = evaluate("pretrained:pendubot", "pendubot", seeds, **kwargs)
    sharded = evaluate(
        "pretrained:pendubot", "pendubot", seeds, backend="ray", backend_options={"shards": 2}, **kwargs
    )
    assert len(set(local.score.tolist())) > 1  # the seeds do differ
    assert sharded.seeds == local.seeds == tuple(seeds)
    np.testing.assert_array_equal(sharded.score, local.score)  # exactly
    np.testing.assert_array_equal(sharded.n_swingups, local.n_swingups)
    assert sharded.trials() == local.trials()  # scores, resets, reset windows per seed
    torch.testing.assert_close(sharded.schedule.targets, local.schedule.targets, rtol=0, atol=0)
    assert sharded.trajectories.trials == (1, 4)
    # a policy's float32 forward rounds differently for another batch size (also in-process): ~1e-6 rad
    np.testing.assert_allclose(sharded.trajectories.states, local.trajectories.states, atol=1e-4)
    # a batch-size-invariant controller gives the same time series bit for bit
    lqr = [evaluate("lqr", "pendubot", seeds, duration=2.0, record=True, **b) for b in ({}, {"backend": "ray"})]
    np.testing.assert_array_equal(lqr[0].trajectories.states, lqr[1].trajectories.states)


@needs_ray
def test_evaluate_recipe_with_backend_ray_writes_the_in_process_results(ray_local, tmp_path):
    common = ["robot=acrobot", "policy=pretrained:acrobot", "seeds=3", "duration=2.0", "plots.enabled=false"]
    common.append("progress=false")
    outputs = {}
    for backend in ("local", "ray"):
        outputs[backend] = tmp_path / f"{backend}.json"
        overrides = [*common, f"backend={backend}", f"output={outputs[backend]}", "ray.shards=3"]
        assert run_hydra_recipe("evaluate", overrides) == 0
    local, sharded = (json.loads(outputs[b].read_text()) for b in ("local", "ray"))
    assert sharded["trials"] == local["trials"] and sharded["mean_score"] == local["mean_score"]


@needs_ray
def test_checkpoint_selection_and_seed_study_on_ray_give_the_in_process_scores(ray_local, tmp_path):
    run = tmp_path / "tiny"
    loop.train(compose_config([*TINY_REALAI, "checkpoint.keep=true", "checkpoint.interval_frames=512"]), run_dir=run)
    common = [f"run={run}", "selection_seeds=[0,1]", "held_out_seeds=[10]", "duration=2.0", "progress=false"]
    results = {}
    for backend in ("local", "ray"):
        output = tmp_path / f"{backend}.json"
        assert run_hydra_recipe("select_checkpoint", [*common, f"backend={backend}", "ray.shards=2",
                                                      f"output={output}", "reuse=false"]) == 0
        results[backend] = json.loads(output.read_text())
    rows = {backend: [(r["frames"], r["scores"]) for r in result["checkpoints"]] for backend, result in results.items()}
    assert rows["ray"] == rows["local"] and len(rows["local"]) == 2
    assert results["ray"]["chosen"] == results["local"]["chosen"]
    assert results["ray"]["held_out"] == results["local"]["held_out"]
    study = ["robot=pendubot", f"runs=[{run}]", "selection_seeds=[0,1]", "held_out_seeds=[10]", "duration=2.0",
             "threshold=0.0", "progress=false", "backend=ray", "ray.shards=2", f"output={tmp_path / 'study.json'}"]
    assert run_hydra_recipe("seed_study", study) == 0
    (summary,) = json.loads((tmp_path / "study.json").read_text())["runs"]
    assert summary["selection"]["scores"] == evaluate(
        load_checkpoint(summary["checkpoint"])["policy"], "pendubot", [0, 1], duration=2.0
    ).score.tolist()


def test_evaluation_backend_is_checked():
    with pytest.raises(ValueError, match=r"unknown backend 'dask'; allowed: \['local', 'ray'\]"):
        evaluate("zero", "acrobot", [0], duration=0.1, backend="dask")
    with pytest.raises(ValueError, match=r"backend_options are for backend='ray'"):
        evaluate("zero", "acrobot", [0], duration=0.1, backend_options={"shards": 2})


# ----------------------------------------------------------------------------------------------- without Ray
def test_without_ray_the_error_names_the_extra(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now fails as if it were not installed
    with pytest.raises(ImportError, match=rf"collector=ray needs Ray.*{EXTRA}"):
        loop.train(compose_config([*TINY, "collector=ray"]), run_dir=tmp_path)
    assert not (tmp_path / "checkpoints").exists()
    with pytest.raises(ImportError, match=rf'backend="ray"\) needs Ray.*{EXTRA}'):
        evaluate("zero", "acrobot", [0, 1], duration=0.1, backend="ray")


def test_ray_collector_config_is_checked(tmp_path):
    from areapo_torchrl.training.config_validation import ConfigError

    bad = ["collector=ray", "collector.num_workers=3", "collector.num_cpus_per_worker=0", "collector.ray_init_config=1"]
    bad.append("collector.connect_timeout_s=0")
    with pytest.raises(ConfigError) as error:
        loop.train(compose_config([*TINY, *bad]), run_dir=tmp_path)
    fields = ("num_workers: must divide", "num_cpus_per_worker: must be", "ray_init_config: must be a mapping")
    for field in (*fields, "connect_timeout_s: must be"):
        assert f"collector.{field}" in str(error.value)


# ----------------------------------------------------------------------------------------------- sweeps
SWEEP_FRAMES = 4096


@needs_ray
def test_parallel_sweep_runs_its_jobs_at_once_each_in_its_own_run_dir(tmp_path):
    """`--multirun seed=0,1 hydra/launcher=ray_sweep`: both smoke jobs overlap in time and each writes its own
    config, log and checkpoints."""
    # 16 batches a job (TINY's 4 take ~1.3 s, less than Ray's 1.4 s between the two jobs' starts on a fast box)
    longer = [o if not o.startswith("algo.total_frames=") else f"algo.total_frames={SWEEP_FRAMES}" for o in TINY]
    command = [sys.executable, "recipes/train.py", "--multirun", "seed=0,1", "hydra/launcher=ray_sweep", *longer]
    command += ["hydra.launcher.ray.init.num_cpus=2", f"hydra.sweep.dir={tmp_path}"]
    env = {**os.environ, "WANDB_MODE": "offline", "RAY_USAGE_STATS_ENABLED": "0"}
    proc = subprocess.run(command, cwd=PROJECT_ROOT, env=env, capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stderr[-3000:]
    jobs = sorted(p for p in tmp_path.iterdir() if p.is_dir())
    assert [p.name for p in jobs] == ["0_smoke_pendubot_seed0", "1_smoke_pendubot_seed1"]
    starts, ends = [], []
    for seed, job in enumerate(jobs):
        state = load_checkpoint(job / "checkpoints" / "last.pt")
        assert state["frames"] == SWEEP_FRAMES and state["config"]["seed"] == seed
        assert (job / "train.log").is_file() and (job / "evaluations.csv").is_file()
        assert f"seed={seed}" in (job / ".hydra" / "overrides.yaml").read_text()
        starts.append((job / ".hydra" / "config.yaml").stat().st_mtime)  # written as the job starts
        ends.append((job / "checkpoints" / "last.pt").stat().st_mtime)
    assert max(starts) < min(ends), f"the two jobs ran one after the other: started {starts}, ended {ends}"
