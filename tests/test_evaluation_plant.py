"""The evaluation loop's plant step against the official reference vectors and dynamics.step."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from areapo_torchrl.envs.dynamics import PlantParams, step
from areapo_torchrl.evaluation import EvaluationPlant

PLANTS = (("model_1.1_sim_v3", "design_C.1/model_1.1"), ("model_1.0", "design_C.1/model_1.0"))
BACKENDS = ("numpy", "torch")


@pytest.fixture(scope="module")
def vectors(reference_dir):
    return dict(np.load(reference_dir / "plant_vectors.npz"))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(("key", "preset"), PLANTS)
def test_one_step_matches_the_official_simulator(vectors, key, preset, backend):
    params = PlantParams.from_preset(preset)
    x, u = (torch.from_numpy(vectors[f"{key}/{name}"]) for name in ("x", "u"))
    for name, dt, integrator in (
        ("rk4_dt0002", 0.002, "rk4"),
        ("rk4_dt001", 0.01, "rk4"),
        ("euler_dt0002", 0.002, "euler"),
    ):
        plant = EvaluationPlant(params, dt, integrator, backend=backend)
        expected = vectors[f"{key}/{name}"]
        got = plant.step(x, plant.clip(u)).numpy()
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(got, step(x, u, params, dt, integrator).numpy(), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(("key", "preset"), PLANTS)
def test_500_step_rollout_matches_the_official_simulator(vectors, key, preset, backend):
    plant = EvaluationPlant(PlantParams.from_preset(preset), 0.002, backend=backend)
    x = torch.from_numpy(vectors[f"{key}/rollout_x0"])
    u = torch.from_numpy(vectors[f"{key}/rollout_u"])
    expected = vectors[f"{key}/rollout_x"]
    for k in range(u.shape[1]):
        x = plant.step(x, plant.clip(u[:, k]))
    np.testing.assert_allclose(x.numpy(), expected[:, -1], rtol=1e-9, atol=1e-9)


def test_clip_and_layout():
    plant = EvaluationPlant(PlantParams.from_preset("design_C.1/model_1.1"), 0.002)
    torque = torch.tensor([[7.0, -9.0], [1.0, 2.0]], dtype=torch.float64)
    assert plant.clip(torque).tolist() == [[6.0, -6.0], [1.0, 2.0]]
    state = torch.rand(3, 4, dtype=torch.float64)
    out = plant.step(state, torch.zeros(3, 2, dtype=torch.float64))
    assert out.shape == (3, 4) and out.T.is_contiguous()  # [N, 4] view of a feature-major [4, N] tensor
    with pytest.raises(ValueError, match="unknown backend 'jax'"):
        EvaluationPlant(plant.params, 0.002, backend="jax")
    with pytest.raises(ValueError, match="unknown integrator"):
        EvaluationPlant(plant.params, 0.002, integrator="rk45")
