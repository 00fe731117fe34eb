"""Controllers: the released weights, policy bundles and checkpoints, pretrained look-up, LQR, the RealAIGym adapter."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from released_policy_reference import numpy_released_policy, random_states

from areapo_torchrl.envs.dynamics import PlantParams, forward_dynamics
from areapo_torchrl.evaluation import (
    DisturbanceSchedule,
    LQRController,
    PolicyController,
    RealAIGymController,
    ZeroController,
    evaluate,
    linearize,
    load_controller,
    simulate,
    solve_care,
)
from areapo_torchrl.evaluation import controllers as controllers_module
from areapo_torchrl.evaluation.lqr import care_residual
from areapo_torchrl.modules.networks import PolicyNetwork
from areapo_torchrl.transforms.functional import encode_observation, normalize_observation


def _released(reference_dir, version, robot):
    return reference_dir / "policies" / f"ar_eapo_{version}_{robot}.npz"


@pytest.mark.parametrize("version", ["v3", "v2"])
@pytest.mark.parametrize("robot", ["acrobot", "pendubot"])
def test_released_weights_reproduce_the_reference_controller(reference_dir, version, robot):
    path = _released(reference_dir, version, robot)
    controller = load_controller(str(path), robot)
    assert isinstance(controller, PolicyController)
    assert controller.max_velocity == (30.0 if version == "v3" else 20.0)
    states = random_states(512)
    with torch.inference_mode():
        torque = controller(states).numpy()
    # both run the network in float32, numpy's BLAS and torch's with their own summation orders, which depend on
    # the CPU: 6e-5 N m apart at most on one AMD EPYC box (1 entry of 1024), < 5e-5 on the earlier Intel ones
    np.testing.assert_allclose(torque, numpy_released_policy(path, states.numpy()), atol=1e-4, rtol=0)
    passive = 1 - (1 if robot == "acrobot" else 0)
    assert np.all(torque[:, passive] == 0) and np.abs(torque).max() <= 6
    # the folded observation maths is the functional one, to the float32 bit the network sees
    many = random_states(20000, seed=2)
    many[:10, :2] = torch.tensor([0.0, 2 * math.pi])
    functional = normalize_observation(
        encode_observation(many, "realaigym", controller.max_velocity),
        controller.obs_mean,
        controller.obs_var,
        controller.obs_eps,
        controller.obs_clip,
    )
    torch.testing.assert_close(controller.observation(many), functional, rtol=0, atol=1e-14)
    assert torch.equal(controller.observation(many).float(), functional.float())
    # the fast MLP path is the network's own deterministic action
    obs = torch.rand(64, 4)
    torch.testing.assert_close(controller.deterministic_action(obs), controller.network.deterministic_action(obs))


def test_released_weights_for_the_other_robot_are_rejected(reference_dir):
    with pytest.raises(ValueError, match="a pendubot policy"):
        load_controller(str(_released(reference_dir, "v3", "pendubot")), "acrobot")


def test_bundle_round_trip_through_checkpoints(reference_dir, tmp_path):
    controller = load_controller(str(_released(reference_dir, "v3", "acrobot")), "acrobot")
    bundle = controller.to_bundle()
    assert set(bundle) == {
        "format_version",
        "robot",
        "encoding",
        "max_velocity",
        "max_torque",
        "torque_limits",
        "network",
        "state_dict",
        "obs_norm",
    }
    assert bundle["torque_limits"] == [0.0, 6.0]
    assert list(bundle["state_dict"]) == [
        "trunk.0.weight",
        "trunk.0.bias",
        "trunk.2.weight",
        "trunk.2.bias",
        "mean.weight",
        "mean.bias",
        "std.weight",
        "std.bias",
    ]
    states = random_states(256, seed=1)
    expected = controller(states)
    torch.testing.assert_close(load_controller(bundle, "acrobot")(states), expected, rtol=0, atol=0)
    checkpoint = tmp_path / "ckpt.pt"
    torch.save({"policy": bundle, "frames": 123, "optimizer": {"lr": torch.tensor(1e-3)}}, checkpoint)
    torch.testing.assert_close(load_controller(str(checkpoint), "acrobot")(states), expected, rtol=0, atol=0)
    with pytest.raises(ValueError, match="is a acrobot policy, but robot='pendubot'"):
        load_controller(str(checkpoint), "pendubot")
    not_a_bundle = tmp_path / "weights.pt"
    torch.save({"model": torch.zeros(3)}, not_a_bundle)
    with pytest.raises(ValueError, match="no policy bundle"):
        load_controller(str(not_a_bundle), "acrobot")


def test_trig_encoded_bundle_without_normalisation():
    network = PolicyNetwork(6, 1, (32, 32), "tanh")
    controller = PolicyController(network, "pendubot", encoding="trig", max_velocity=20.0, max_torque=5.0)
    rebuilt = load_controller(controller.to_bundle(), "pendubot")
    states = random_states(16)
    torch.testing.assert_close(rebuilt(states), controller(states))
    float32_torque = controller(states)
    controller.double()  # the fast path follows a dtype change of the network
    assert controller.network.mean.weight.dtype == torch.float64
    torch.testing.assert_close(controller(states), float32_torque, rtol=0, atol=1e-5)
    assert controller(states)[:, 1].abs().max() == 0 and controller(states)[:, 0].abs().max() <= 5.0


def test_pretrained_lookup(tmp_path, monkeypatch, reference_dir):
    monkeypatch.setattr(controllers_module, "PRETRAINED_DIR", tmp_path)
    with pytest.raises(ValueError, match=r"no pretrained policy 'pretrained:acrobot'.*available: none shipped yet"):
        load_controller("pretrained:acrobot", "acrobot")
    bundle = load_controller(str(_released(reference_dir, "v3", "acrobot")), "acrobot").to_bundle()
    torch.save({"policy": bundle}, tmp_path / "acrobot.pt")
    assert isinstance(load_controller("pretrained:acrobot", "acrobot"), PolicyController)
    with pytest.raises(ValueError, match=r"available: \['pretrained:acrobot'\]"):
        load_controller("pretrained:pendubot", "pendubot")


def test_bad_specs_name_the_problem():
    with pytest.raises(ValueError, match="bad policy spec 'nonsense'"):
        load_controller("nonsense", "acrobot")
    with pytest.raises(ValueError, match="unknown robot 'cartpole'"):
        load_controller("zero", "cartpole")
    with pytest.raises(TypeError, match="controller spec must be"):
        load_controller(3, "acrobot")
    with pytest.raises(ValueError, match=r"missing keys \[.format_version."):
        load_controller({"robot": "acrobot"}, "acrobot")
    assert isinstance(load_controller("zero", "acrobot"), ZeroController)
    assert load_controller("zero", "pendubot")(torch.ones(3, 4, dtype=torch.float64)).abs().max() == 0


def test_care_solver():
    rng = np.random.default_rng(0)
    for _ in range(5):
        a, b = rng.normal(size=(4, 4)), rng.normal(size=(4, 1))
        q, r = np.diag(rng.uniform(0.5, 5, 4)), np.array([[rng.uniform(0.1, 2)]])
        p = solve_care(a, b, q, r)
        assert care_residual(a, b, q, r, p) < 1e-9 * max(1.0, np.abs(p).max())
        assert np.all(np.linalg.eigvalsh(p) > 0)
        assert np.all(np.linalg.eigvals(a - b @ np.linalg.solve(r, b.T) @ p).real < 0)
    with pytest.raises(ValueError, match="stabilis"):
        solve_care(np.eye(2), np.zeros((2, 1)), np.eye(2), np.eye(1))


def test_linearisation_matches_finite_differences():
    plant = PlantParams.from_preset("design_C.1/model_1.1")
    a, b = linearize(plant)
    x0, eps = torch.tensor([math.pi, 0, 0, 0], dtype=torch.float64), 1e-6
    for j in range(4):
        dx = torch.zeros(4, dtype=torch.float64)
        dx[j] = eps
        fd = (
            forward_dynamics(x0 + dx, torch.zeros(2, dtype=torch.float64), plant)
            - forward_dynamics(x0 - dx, torch.zeros(2, dtype=torch.float64), plant)
        ) / (2 * eps)
        np.testing.assert_allclose(a[:, j], fd.numpy(), atol=1e-6)
    assert b.shape == (4, 2) and np.all(b[:2] == 0)


@pytest.mark.parametrize(("robot", "spread"), [("acrobot", 0.01), ("pendubot", 0.05)])
def test_lqr_stabilises_the_upright(robot, spread):
    controller = load_controller("lqr", robot)
    assert isinstance(controller, LQRController)
    g = torch.Generator().manual_seed(3)
    noise = spread * torch.randn(8, 4, generator=g, dtype=torch.float64)
    x0 = torch.tensor([math.pi, 0.0, 0.0, 0.0], dtype=torch.float64) + noise
    x0[0, 0] += 2 * math.pi  # a wound-up shoulder is the same upright
    rollout = simulate(controller, DisturbanceSchedule.empty(8), duration=5.0, initial_state=x0, record=True)
    assert bool(rollout.up[1:].all())  # never leaves the goal region
    final = rollout.trajectories.states[-1]
    np.testing.assert_allclose(np.mod(final[:, 0], 2 * math.pi) - math.pi, 0, atol=1e-3)
    np.testing.assert_allclose(final[:, 1:], 0, atol=1e-3)
    assert np.abs(rollout.trajectories.torques).max() <= 6


class FakeRealAIGymController:
    """Duck-typed RealAIGym controller: the official wrapper calls ``get_control_output_`` after ``init``."""

    def __init__(self, gain):
        self.gain, self.calls, self.initialised = gain, [], 0

    def init(self):
        self.initialised += 1

    def get_control_output_(self, x, t=None):
        self.calls.append(t)
        return np.array([0.0, -self.gain * np.sin(x[1]) - 0.3 * x[3]])


class TorchEquivalent(torch.nn.Module):
    def forward(self, state):
        return torch.stack((torch.zeros_like(state[:, 0]), -2.0 * torch.sin(state[:, 1]) - 0.3 * state[:, 3]), 1)


def test_realaigym_adapter_matches_an_equivalent_batched_controller():
    made = []

    def factory():
        made.append(FakeRealAIGymController(2.0))
        return made[-1]

    adapter = RealAIGymController(factory=factory)
    kwargs = dict(seeds=[0, 1], duration=5.0, record=True)
    ours = evaluate(adapter, "acrobot", **kwargs)
    reference = evaluate(TorchEquivalent(), "acrobot", **kwargs)
    np.testing.assert_allclose(ours.trajectories.states, reference.trajectories.states, rtol=0, atol=1e-12)
    assert len(made) == 2 and all(c.initialised == 1 for c in made)
    for i, instance in enumerate(made):
        steps_under_policy = int(np.sum(~ours.trajectories.reset_mode[:, i]))
        assert len(instance.calls) == steps_under_policy < 2501  # never called during the reset window
        assert instance.calls[0] == 0.0
    with pytest.raises(TypeError, match="neither get_control_output_"):
        RealAIGymController(object())
    with pytest.raises(ValueError, match="exactly one"):
        RealAIGymController()
    prototype = RealAIGymController(FakeRealAIGymController(2.0))
    assert prototype(torch.zeros(3, 4, dtype=torch.float64)).shape == (3, 2)
