"""RealAIGym leaderboard export: the numpy controller file reproduces PolicyController and its scores; bad input."""

from __future__ import annotations

import ast
import importlib.util
import math
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import torch

from areapo_torchrl.evaluation import PolicyController, RealAIGymController, evaluate, load_controller
from areapo_torchrl.export import STAGES, export_realaigym, load_exported_controller
from areapo_torchrl.modules.networks import PolicyNetwork
from areapo_torchrl.transforms.functional import observation_dim

RECIPE = Path(__file__).resolve().parents[1] / "recipes" / "export_realaigym.py"
# N m: the float32 MLP rounds differently in torch (batched GEMM) and numpy (GEMV); on these states each is up to
# 5e-5 N m from the same MLP evaluated in float64, so they differ by float32 round-off only
TORQUE_ATOL = 1e-4


class StandInAbstractController:
    """``double_pendulum.controller.abstract_controller.AbstractController`` where the package is absent: identity
    filter, no friction or gravity compensation (what the competition wrapper's direct ``get_control_output_`` sees)."""

    def __init__(self):
        self.initialised = 0

    def init(self):
        self.initialised += 1
        self.init_()

    def init_(self):
        pass

    def get_control_output(self, x, t=None):
        return np.asarray(self.get_control_output_(x, t))


@pytest.fixture
def abstract_controller(monkeypatch):
    """The real ``double_pendulum`` base class if installed, else the stand-in (for this test only)."""
    try:
        from double_pendulum.controller.abstract_controller import AbstractController
    except ImportError:
        modules = {name: types.ModuleType(name) for name in ("double_pendulum", "double_pendulum.controller")}
        base = types.ModuleType("double_pendulum.controller.abstract_controller")
        base.AbstractController = StandInAbstractController
        modules[base.__name__] = base
        for name, module in modules.items():
            monkeypatch.setitem(sys.modules, name, module)
        return StandInAbstractController
    return AbstractController


def _states(n, seed=0):
    """Wound-up angles (±4π) and velocities past v_max (±35 rad/s), plus the upright and the hanging rest."""
    g = torch.Generator().manual_seed(seed)
    q = (torch.rand(n, 2, generator=g, dtype=torch.float64) - 0.5) * 8 * math.pi
    qd = (torch.rand(n, 2, generator=g, dtype=torch.float64) - 0.5) * 70
    special = torch.tensor([[math.pi, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [-math.pi, 2 * math.pi, 1.0, -1.0]])
    return torch.cat((special.double(), torch.cat((q, qd), 1)))


def _random_bundle(robot, activation, encoding, normalise, seed=0):
    torch.manual_seed(seed)
    dim = observation_dim(encoding)
    network = PolicyNetwork(dim, 1, (32, 16), activation)
    for p in network.parameters():
        torch.nn.init.normal_(p, std=0.7)  # a policy far from its near-zero init, so every torque is exercised
    obs_norm = None
    if normalise:
        obs_norm = {"mean": torch.linspace(-0.3, 0.3, dim), "var": torch.linspace(0.05, 0.8, dim)}
        obs_norm |= {"count": 1.0e6, "eps": 1e-8, "clip": 3.0}  # a small clip, so clipping is exercised
    controller = PolicyController(network, robot, encoding=encoding, max_velocity=20.0, obs_norm=obs_norm)
    return controller.to_bundle()


def _policies(reference_dir=None):
    specs = {f"pretrained:{robot}": (f"pretrained:{robot}", robot) for robot in ("acrobot", "pendubot")}
    if reference_dir is not None:
        specs["released v3 pendubot"] = (str(reference_dir / "policies" / "ar_eapo_v3_pendubot.npz"), "pendubot")
    return specs


def _assert_same_torques(exported, controller, states):
    ours = controller(states).detach().numpy()
    theirs = np.stack([exported.get_control_output_(x.copy(), 0.0) for x in states.numpy()])
    np.testing.assert_allclose(theirs, ours, rtol=0, atol=TORQUE_ATOL)
    np.testing.assert_allclose(
        np.stack([exported.observation(x) for x in states.numpy()]), controller.observation(states).numpy(), atol=1e-12
    )
    return theirs


@pytest.mark.parametrize("stage", STAGES)
def test_exported_shipped_and_released_policies_give_our_torques(tmp_path, abstract_controller, reference_dir, stage):
    states = _states(1000)
    for label, (spec, robot) in _policies(reference_dir).items():
        export = export_realaigym(spec, robot, tmp_path / label.replace(" ", "_"), stage=stage, username="someone")
        exported = load_exported_controller(export.controller_file)
        assert isinstance(exported, abstract_controller)
        torques = _assert_same_torques(exported, load_controller(spec, robot), states)
        passive = 0 if robot == "acrobot" else 1
        assert np.all(torques[:, passive] == 0) and np.abs(torques[:, 1 - passive]).max() > 5  # saturating somewhere


@pytest.mark.parametrize(
    ("activation", "encoding", "normalise"),
    [
        ("tanh", "realaigym", False),
        ("elu", "trig", True),
        ("silu", "realaigym", True),
        ("leaky_relu", "trig", False),
        ("relu", "trig_unwrapped", True),
    ],
)
def test_exported_generic_policies_give_our_torques(tmp_path, abstract_controller, activation, encoding, normalise):
    bundle = _random_bundle("acrobot", activation, encoding, normalise)
    export = export_realaigym(bundle, "acrobot", tmp_path)
    exported = load_exported_controller(export.controller_file)
    _assert_same_torques(exported, load_controller(bundle, "acrobot"), _states(500, seed=1))
    arrays = np.load(export.weights_file, allow_pickle=False)
    assert str(arrays["activation"]) == activation and bool(arrays["normalize"]) == normalise
    assert str(arrays["source"]) == "policy bundle"


def test_a_checkpoint_path_exports_like_its_bundle(tmp_path, abstract_controller):
    bundle = _random_bundle("pendubot", "relu", "trig", True, seed=3)
    path = tmp_path / "run" / "best.pt"
    path.parent.mkdir()
    torch.save({"policy": bundle}, path)
    export = export_realaigym(path, "pendubot", tmp_path / "out")
    exported = load_exported_controller(export.controller_file)
    _assert_same_torques(exported, load_controller(bundle, "pendubot"), _states(200, seed=4))
    assert exported.encoding == "trig" and f"source = {str(path)!r}" in export.controller_file.read_text()


@pytest.mark.parametrize(
    ("policy", "robot", "protocol", "stage", "duration"),
    [
        ("pretrained:pendubot", "pendubot", "sim_2025", "sim", 12.0),  # 3 of the 15 resets
        ("ar_eapo_v3hw_pendubot.npz", "pendubot", "hardware_2025", "hardware", 10.0),  # two outputs; 2 or 3 resets
    ],
)
def test_exported_controller_scores_what_the_policy_scores(
    tmp_path, abstract_controller, reference_dir, policy, robot, protocol, stage, duration
):
    """Through the RealAIGym adapter (called only outside the reset windows, as the official wrapper), seeds 0, 1."""
    spec = policy if policy.startswith("pretrained:") else str(reference_dir / "policies" / policy)
    export = export_realaigym(spec, robot, tmp_path, stage=stage)
    adapter = RealAIGymController(load_exported_controller(export.controller_file))
    kwargs = dict(seeds=[0, 1], protocol=protocol, duration=duration, record=True)
    theirs = evaluate(adapter, robot, **kwargs)
    ours = evaluate(load_controller(spec, robot), robot, **kwargs)
    assert ours.score.min() > 0.25  # it swings up and holds
    np.testing.assert_allclose(theirs.score, ours.score, rtol=0, atol=2e-3)  # a few ms of uptime at most (chaos)
    np.testing.assert_array_equal(theirs.n_swingups, ours.n_swingups)
    # the first 2 s of the trajectories agree to float32 round-off grown by the dynamics (measured: 1e-6 rad in
    # simulation; on the hardware plant, whose Coulomb friction is steep near rest, 4e-5 on an Intel box and 2e-4 on
    # an AMD EPYC one, whose float32 BLAS sums in another order); later, chaos takes over
    np.testing.assert_allclose(theirs.trajectories.states[:1000], ours.trajectories.states[:1000], atol=1e-3)


def test_controller_file_is_a_leaderboard_module_of_numpy_and_double_pendulum_only(tmp_path, abstract_controller):
    description = "An AR-EAPO policy's \"quoted\" description"
    for stage, csv_path in (("sim", "mine/sim_swingup.csv"), ("hardware", "trajectory.csv")):
        export = export_realaigym(
            "pretrained:acrobot", "acrobot", tmp_path / stage, name="mine", stage=stage, username="me",
            description=description, simple_name="Mine",
        )  # fmt: skip
        assert sorted(p.name for p in (tmp_path / stage).iterdir()) == ["con_mine.py", "mine_policy.npz"]
        source = export.controller_file.read_text()
        imports = set()
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.Import):
                imports |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom):
                imports.add(node.module.split(".")[0])
        assert imports == {"pathlib", "numpy", "double_pendulum"}  # no torch, torchrl or areapo_torchrl
        module = {"__file__": str(export.controller_file), "__name__": "con_mine"}
        exec(compile(source, str(export.controller_file), "exec"), module)
        assert module["leaderboard_config"] == {
            "csv_path": csv_path,
            "name": "mine",
            "simple_name": "Mine",
            "short_description": description,
            "readme_path": "readmes/mine.md",
            "username": "me",
        }
        assert module["robot"] == "acrobot" and module["dt"] == 0.002  # what the hardware stage's script reads
        assert isinstance(module["controller"], abstract_controller)
        assert export.folder == ("leaderboard/acrobot/simulation_v3" if stage == "sim" else "experiments/icra_2025")
        assert export.command.endswith("con_mine.py")


def test_bad_input_is_refused_and_nothing_is_half_written(tmp_path, abstract_controller):
    out = tmp_path / "out"
    with pytest.raises(ValueError, match="bad policy spec 'nope'"):
        export_realaigym("nope", "pendubot", out)
    with pytest.raises(ValueError, match="only a policy can be exported"):
        export_realaigym("zero", "pendubot", out)
    for name in ("1st", "con-x", "a b", ""):
        with pytest.raises(ValueError, match="Python identifier"):
            export_realaigym("pretrained:pendubot", "pendubot", out, name=name)
    with pytest.raises(ValueError, match="no commas"):
        export_realaigym("pretrained:pendubot", "pendubot", out, description="fast, robust")
    with pytest.raises(ValueError, match="at most 100"):
        export_realaigym("pretrained:pendubot", "pendubot", out, description="x" * 101)
    with pytest.raises(ValueError, match="unknown stage"):
        export_realaigym("pretrained:pendubot", "pendubot", out, stage="real")
    with pytest.raises(ValueError, match="acrobot policy"):
        export_realaigym("pretrained:acrobot", "pendubot", out)
    assert not out.exists() or not any(out.iterdir())

    export = export_realaigym("pretrained:pendubot", "pendubot", out)
    before = export.controller_file.read_bytes(), export.weights_file.read_bytes()
    with pytest.raises(FileExistsError, match="--force"):
        export_realaigym("pretrained:acrobot", "acrobot", out)
    assert (export.controller_file.read_bytes(), export.weights_file.read_bytes()) == before
    export_realaigym("pretrained:acrobot", "acrobot", out, force=True, username="me")
    assert "'acrobot'" in export.controller_file.read_text()
    assert sorted(p.name for p in out.iterdir()) == ["areapo_torchrl_policy.npz", "con_areapo_torchrl.py"]


@pytest.mark.parametrize("robot", ["acrobot", "pendubot"])
def test_two_output_hardware_policies_export_with_their_per_joint_limits(
    tmp_path, abstract_controller, reference_dir, robot
):
    spec = str(reference_dir / "policies" / f"ar_eapo_v3hw_{robot}.npz")
    controller = load_controller(spec, robot)
    passive = 0 if robot == "acrobot" else 1
    with pytest.raises(ValueError, match=f"passive joint {passive + 1}.*--stage hardware"):
        export_realaigym(spec, robot, tmp_path)  # the simulation stage allows no torque on the passive joint
    assert not tmp_path.exists() or not any(tmp_path.iterdir())
    export = export_realaigym(spec, robot, tmp_path, stage="hardware")
    exported = load_exported_controller(export.controller_file)
    expected_limits = [0.5, 6.0] if robot == "acrobot" else [6.0, 0.5]
    assert exported.torque_limits.tolist() == expected_limits and exported.max_velocity == controller.max_velocity
    torques = _assert_same_torques(exported, controller, _states(1000, seed=2))
    assert 0.3 < np.abs(torques[:, passive]).max() <= 0.5  # the passive motor gets up to 0.5 N m
    assert np.abs(torques[:, 1 - passive]).max() > 5


def test_recipe(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("export_realaigym_recipe", RECIPE)
    recipe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(recipe)
    out = tmp_path / "submission"
    assert recipe.main(["pretrained:pendubot", "--robot", "pendubot", "--output", str(out), "--name", "ours"]) == 0
    printed = capsys.readouterr().out
    assert "leaderboard/pendubot/simulation_v3" in printed and "calculate_leaderboard_score.py con_ours.py" in printed
    assert "--username" in printed  # the reminder
    assert recipe.main(["pretrained:pendubot", "--robot", "pendubot", "--output", str(out), "--name", "ours"]) == 2
    assert "refusing to overwrite" in capsys.readouterr().err
    assert recipe.main(["nope", "--robot", "pendubot", "--output", str(out)]) == 2
    assert "bad policy spec" in capsys.readouterr().err
    args = ["pretrained:pendubot", "--robot", "pendubot", "--output", str(out), "--name", "ours", "--force"]
    assert recipe.main([*args, "--stage", "hardware", "--username", "me"]) == 0
    assert "experiments/icra_2025" in capsys.readouterr().out
