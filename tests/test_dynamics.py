"""Plant dynamics against the official RealAIGym code: reference vectors, protocol trials, §1.4 values."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from areapo_torchrl.envs import (
    PLANT_VECTOR_FIELDS,
    PlantBatch,
    PlantParams,
    clip_torque,
    coriolis_matrix,
    end_effector_height,
    forward_dynamics,
    forward_kinematics,
    friction_vector,
    gravity_vector,
    mass_matrix,
    step,
)

RTOL = 1e-10
#: reference-file plant name -> our preset
PLANTS = {"model_1.1_sim_v3": "design_C.1/model_1.1", "model_1.0": "design_C.1/model_1.0"}
PROTOCOL_TRIALS = ("acrobot_zero", "acrobot_ar_eapo_v3", "pendubot_zero", "pendubot_ar_eapo_v3")
ICRA_PLANT = PlantParams.from_preset("design_C.1/model_1.1")


def rel_error(actual: torch.Tensor, expected: np.ndarray | torch.Tensor, sample_dims: int = 1) -> float:
    """max over samples of max|a − b| / max|b| (norm-wise relative error per sample; exact zeros give 0)."""
    expected = torch.as_tensor(expected, dtype=torch.float64)
    assert actual.shape == expected.shape, (actual.shape, expected.shape)
    diff = (actual.to(torch.float64) - expected).abs().reshape(*expected.shape[:sample_dims], -1).amax(-1)
    scale = expected.abs().reshape(*expected.shape[:sample_dims], -1).amax(-1)
    return float((diff / scale.clamp_min(1e-300)).max())


@pytest.fixture(scope="module")
def vectors(reference_dir):
    with np.load(reference_dir / "plant_vectors.npz") as data:
        return {key: data[key] for key in data.files}


def _t(array: np.ndarray) -> torch.Tensor:
    return torch.as_tensor(array, dtype=torch.float64)


@pytest.mark.parametrize("name", PLANTS)
def test_preset_parameters_match_reference(vectors, name):
    assert np.array_equal(np.array(PlantParams.from_preset(PLANTS[name]).as_vector()), vectors[f"{name}/params"])


@pytest.mark.parametrize("name", PLANTS)
def test_plant_terms_match_reference(vectors, name):
    p = PlantParams.from_preset(PLANTS[name])
    x, u = _t(vectors[f"{name}/x"]), _t(vectors[f"{name}/u"])
    q, qd = x[:, :2], x[:, 2:]
    assert rel_error(mass_matrix(q, p), vectors[f"{name}/mass_matrix"]) <= RTOL
    assert rel_error(coriolis_matrix(q, qd, p), vectors[f"{name}/coriolis_matrix"]) <= RTOL
    assert rel_error(gravity_vector(q, p), vectors[f"{name}/gravity_vector"]) <= RTOL
    friction = friction_vector(qd, p)
    if p.b == (0.0, 0.0) and p.cf == (0.0, 0.0):
        assert torch.count_nonzero(friction) == 0 and not vectors[f"{name}/friction_vector"].any()
    else:
        assert rel_error(friction, vectors[f"{name}/friction_vector"]) <= RTOL
    assert rel_error(forward_dynamics(x, u, p), vectors[f"{name}/rhs"]) <= RTOL
    assert rel_error(forward_kinematics(q, p)[1], vectors[f"{name}/ee_pos"]) <= RTOL


@pytest.mark.parametrize("name", PLANTS)
@pytest.mark.parametrize(
    ("key", "dt", "integrator"),
    [("rk4_dt0002", 0.002, "rk4"), ("rk4_dt001", 0.01, "rk4"), ("euler_dt0002", 0.002, "euler")],
)
def test_one_step_matches_reference(vectors, name, key, dt, integrator):
    p = PlantParams.from_preset(PLANTS[name])
    x, u = _t(vectors[f"{name}/x"]), _t(vectors[f"{name}/u"])
    assert rel_error(step(x, u, p, dt, integrator), vectors[f"{name}/{key}"]) <= RTOL


@pytest.mark.parametrize("name", PLANTS)
def test_rollouts_match_reference_step_by_step(vectors, name):
    p = PlantParams.from_preset(PLANTS[name])
    x_ref, u = _t(vectors[f"{name}/rollout_x"]), _t(vectors[f"{name}/rollout_u"])  # [8, 501, 4], [8, 500, 2]
    assert torch.equal(x_ref[:, 0], _t(vectors[f"{name}/rollout_x0"]))
    # teacher forced: every transition x[k] -> x[k+1] in one batched call
    assert rel_error(step(x_ref[:, :-1], u, p, 0.002), x_ref[:, 1:], sample_dims=2) <= RTOL
    # free-running: the 1 s rollouts stay within the tolerance at every step
    x = x_ref[:, 0]
    for k in range(u.shape[1]):
        x = step(x, u[:, k], p, 0.002)
        assert rel_error(x, x_ref[:, k + 1]) <= RTOL, f"step {k + 1}"


@pytest.mark.parametrize("trial", PROTOCOL_TRIALS)
def test_protocol_transitions_teacher_forced(reference_dir, trial):
    with np.load(reference_dir / "protocol" / f"{trial}_seed0.npz") as data:
        x, u = _t(data["X"]), _t(data["U"])
    assert x.shape == (30001, 4) and u.shape == (30000, 2)
    assert rel_error(step(x[:-1], u, ICRA_PLANT, 0.002), x[1:]) <= RTOL


# -------------------------------------------------------------------------------- realaigym.md §1.4
X_14 = (0.5, -0.3, 1.0, -2.0)


def test_section_1_4_plant_terms():
    x = torch.tensor(X_14, dtype=torch.float64)
    q, qd = x[:2], x[2:]
    m_ref = [[0.16890345464726259, 0.08143169712356214], [0.08143169712356214, 0.05086984812807257]]
    c_ref = [[-0.037815550997601505, -0.018907775498800752], [-0.009453887749400376, 0.0]]
    g_ref = [-1.3925539125003057, -0.31174040853276874]
    rhs_ref = [1.0, -2.0, -106.62402027907183, 204.05581669016595]
    assert rel_error(mass_matrix(q, ICRA_PLANT), np.array(m_ref), 0) <= RTOL
    assert rel_error(coriolis_matrix(q, qd, ICRA_PLANT), np.array(c_ref), 0) <= RTOL
    assert rel_error(gravity_vector(q, ICRA_PLANT), np.array(g_ref), 0) <= RTOL
    assert rel_error(forward_dynamics(x, x.new_tensor([0.0, 2.0]), ICRA_PLANT), np.array(rhs_ref), 0) <= RTOL


@pytest.mark.parametrize(
    ("torque", "expected"),
    [
        ((0.0, 2.0), (0.5017868548759564, -0.30359211382285617, 0.786903980284829, -1.5922212079453018)),
        ((2.0, 0.0), (0.5020564631809008, -0.3041021992379642, 1.056383080514007, -2.1020351169906273)),
    ],
)
def test_section_1_4_rk4_step(torque, expected):
    x = torch.tensor(X_14, dtype=torch.float64)
    assert rel_error(step(x, x.new_tensor(torque), ICRA_PLANT, 0.002), np.array(expected), 0) <= RTOL


def test_section_1_4_free_fall():
    x = torch.tensor([math.pi / 2, 0.0, 0.0, 0.0], dtype=torch.float64)
    zero = torch.zeros(2, dtype=torch.float64)
    for _ in range(500):
        x = step(x, zero, ICRA_PLANT, 0.002)
    expected = (-0.7165857527292759, -0.7260266793406245, 5.314222362757893, -0.7868430621789061)
    assert rel_error(x, np.array(expected), 0) <= RTOL


def test_section_1_4_upright_height():
    upright = torch.tensor([math.pi, 0.0, 0.0, 0.0], dtype=torch.float64)
    assert end_effector_height(upright, ICRA_PLANT).item() == pytest.approx(0.5, abs=1e-15)
    assert end_effector_height(upright[:2], ICRA_PLANT).item() == pytest.approx(0.5, abs=1e-15)
    assert end_effector_height(torch.zeros(4, dtype=torch.float64), ICRA_PLANT).item() == pytest.approx(-0.5)


# ------------------------------------------------------------------------------ precision, grads, devices
@pytest.mark.parametrize("name", PLANTS)
def test_float32_agrees_with_float64(vectors, name):
    p = PlantParams.from_preset(PLANTS[name])
    x, u = _t(vectors[f"{name}/x"]), _t(vectors[f"{name}/u"])
    for dt in (0.002, 0.01):
        x64 = step(x, u, p, dt)
        x32 = step(x.float(), u.float(), p, dt)
        assert x32.dtype == torch.float32
        err = rel_error(x32, x64)
        assert err < 1e-5, err
    rhs32 = forward_dynamics(x.float(), u.float(), p)
    assert rel_error(rhs32, forward_dynamics(x, u, p)) < 1e-4


def test_batched_shapes_and_broadcast_agree_with_rows(vectors):
    x, u = _t(vectors["model_1.0/x"]), _t(vectors["model_1.0/u"])
    p = PlantParams.from_preset("design_C.1/model_1.0")
    batched = step(x.reshape(4, 16, 4), u.reshape(4, 16, 2), p, 0.002)
    assert batched.shape == (4, 16, 4)
    rows = torch.stack([step(x[i], u[i], p, 0.002) for i in range(x.shape[0])])
    assert torch.allclose(batched.reshape(-1, 4), rows, rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("preset", list(PLANTS.values()))
def test_gradcheck(vectors, preset):
    p = PlantParams.from_preset(preset)
    x = _t(vectors["model_1.0/x"][:3]).clone().requires_grad_(True)
    u = _t(vectors["model_1.0/u"][:3]).clone().requires_grad_(True)
    assert torch.autograd.gradcheck(lambda a, b: forward_dynamics(a, b, p), (x, u))
    # keep u inside the torque limit: the clip has no derivative at its kinks
    u_inside = (0.5 * u).detach().requires_grad_(True)
    assert torch.autograd.gradcheck(lambda a, b: step(a, b, p, 0.01), (x, u_inside))
    assert torch.autograd.gradcheck(lambda a, b: step(a, b, p, 0.002, "euler"), (x, u_inside))


def test_torque_is_clipped_to_the_limit_on_both_joints():
    x = torch.tensor([[0.1, 0.2, 0.3, 0.4]], dtype=torch.float64)
    big = torch.tensor([[50.0, -50.0]], dtype=torch.float64)
    at_limit = torch.tensor([[6.0, -6.0]], dtype=torch.float64)
    assert torch.equal(clip_torque(big, ICRA_PLANT), at_limit)
    assert torch.equal(step(x, big, ICRA_PLANT, 0.002), step(x, at_limit, ICRA_PLANT, 0.002))


def _devices() -> list[str]:
    # "meta" has no data: it shows that nothing in the maths pins tensors to the CPU
    return ["cpu", "meta"] + (["cuda"] if torch.cuda.is_available() else [])


@pytest.mark.parametrize("device", _devices())
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_device_and_dtype_follow_the_input(device, dtype):
    x = torch.zeros(5, 4, dtype=dtype, device=device)
    u = torch.zeros(5, 2, dtype=dtype, device=device)
    for out in (
        step(x, u, ICRA_PLANT, 0.002),
        forward_dynamics(x, u, ICRA_PLANT),
        mass_matrix(x[:, :2], ICRA_PLANT),
    ):
        assert out.device.type == device and out.dtype == dtype
    if device != "meta":
        moved = step(
            torch.tensor(X_14, dtype=dtype, device=device),
            torch.tensor([0.0, 2.0], dtype=dtype, device=device),
            ICRA_PLANT,
            0.002,
        )
        ref = step(torch.tensor(X_14, dtype=dtype), torch.tensor([0.0, 2.0], dtype=dtype), ICRA_PLANT, 0.002)
        assert torch.allclose(moved.cpu(), ref, rtol=1e-6)


# ------------------------------------------------------------------------------------------ bad input
def test_unknown_preset_names_the_allowed_ones():
    with pytest.raises(ValueError, match=r"unknown plant preset 'design_X'.*design_C\.1/model_1\.1"):
        PlantParams.from_preset("design_X")


@pytest.mark.parametrize("dt", [0.0, -0.002, float("nan")])
def test_non_positive_dt(dt):
    with pytest.raises(ValueError, match=r"dt must be a finite number > 0 \(seconds\)"):
        step(torch.zeros(4), torch.zeros(2), ICRA_PLANT, dt)


def test_unknown_integrator():
    with pytest.raises(ValueError, match=r"unknown integrator 'rk45'"):
        step(torch.zeros(4), torch.zeros(2), ICRA_PLANT, 0.002, "rk45")


@pytest.mark.parametrize(
    ("state", "torque", "match"),
    [
        (torch.zeros(3), torch.zeros(2), r"state must have shape \[\.\.\., 4\], got \(3,\)"),
        (torch.zeros(5, 4), torch.zeros(5, 1), r"torque must have shape \[\.\.\., 2\], got \(5, 1\)"),
        (torch.zeros(5, 4), torch.zeros(5, 3), r"torque must have shape \[\.\.\., 2\], got \(5, 3\)"),
        (torch.zeros(()), torch.zeros(2), r"state must have shape"),
    ],
)
def test_wrong_shapes(state, torque, match):
    with pytest.raises(ValueError, match=match):
        step(state, torque, ICRA_PLANT, 0.002)


def test_bad_plant_params():
    with pytest.raises(ValueError, match=r"PlantParams\.m must be > 0"):
        PlantParams(m=(0.0, 1.0), l=(1.0, 1.0), r=(0.5, 0.5), I=(1.0, 1.0))
    with pytest.raises(ValueError, match=r"PlantParams\.l must have 2 entries"):
        PlantParams(m=(1.0, 1.0), l=(1.0,), r=(0.5, 0.5), I=(1.0, 1.0))
    with pytest.raises(TypeError, match=r"must be a torch\.Tensor"):
        mass_matrix(np.zeros(2), ICRA_PLANT)


# ------------------------------------------------------------------------------- per-env parameters (PlantBatch)
def _random_plants(n: int, seed: int = 0) -> list[PlantParams]:
    """n perturbed model-1.0 plants: every parameter off nominal, some friction terms exactly 0."""
    from dataclasses import replace

    g = torch.Generator().manual_seed(seed)
    base = PlantParams.from_preset("design_C.1/model_1.0")
    u = lambda: 0.8 + 0.4 * float(torch.rand((), generator=g))  # noqa: E731
    return [
        replace(
            base,
            m=(base.m[0] * u(), base.m[1] * u()),
            r=(base.r[0] * u(), base.r[1] * u()),
            I=(base.I[0] * u(), base.I[1] * u()),
            Ir=base.Ir * u(),
            b=(0.0, 0.0) if i == 0 else (base.b[0] * u(), base.b[1] * u()),
            cf=(0.0, base.cf[1] * u()) if i == 1 else (base.cf[0] * u(), base.cf[1] * u()),
            torque_gain=1.0 if i == 2 else u(),
        )
        for i in range(n)
    ]


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_batched_parameters_step_bit_for_bit_as_per_env_scalar_plants(dtype, integrator):
    plants = _random_plants(6)
    batch = PlantBatch.from_params(plants)
    g = torch.Generator().manual_seed(1)
    x = torch.randn(6, 4, generator=g, dtype=dtype) * torch.tensor([3.0, 3.0, 10.0, 10.0], dtype=dtype)
    x[3, 2:] = 0.0  # friction at q̇ = 0
    tau = torch.randn(6, 2, generator=g, dtype=dtype) * 4
    out = step(x, tau, batch, 0.01, integrator)
    assert out.dtype == dtype
    assert torch.equal(out, torch.stack([step(x[i], tau[i], plants[i], 0.01, integrator) for i in range(6)]))
    for fn in (
        lambda p, i=slice(None): mass_matrix(x[i, :2], p),
        lambda p, i=slice(None): gravity_vector(x[i, :2], p),
        lambda p, i=slice(None): friction_vector(x[i, 2:], p),
        lambda p, i=slice(None): coriolis_matrix(x[i, :2], x[i, 2:], p),
        lambda p, i=slice(None): forward_dynamics(x[i], tau[i], p),
    ):
        assert torch.equal(fn(batch), torch.stack([fn(plants[i], i) for i in range(6)]))


def test_plant_batch_of_the_nominal_plant_steps_as_the_plant():
    plant = PlantParams.from_preset("design_C.1/model_1.0")
    x = torch.randn(5, 4) * 3
    tau = torch.randn(5, 2) * 4
    assert torch.equal(step(x, tau, PlantBatch.nominal(plant, (5,)), 0.01), step(x, tau, plant, 0.01))


def test_plant_batch_rows_round_trip_and_torque_gain_scales_the_torque():
    plants = _random_plants(3)
    batch = PlantBatch.from_params(plants)
    assert [batch.params(i) for i in range(3)] == plants
    plant = PlantParams.from_preset("design_C.1/model_1.1")
    doubled = PlantParams.from_preset("design_C.1/model_1.1", torque_gain=2.0)
    x, tau = torch.tensor([[0.3, -0.2, 0.0, 0.0]]), torch.tensor([[1.0, -0.5]])
    assert torch.allclose(forward_dynamics(x, tau, doubled), forward_dynamics(x, 2 * tau, plant))


def test_friction_at_zero_velocity():
    # F(0) = 0 for every plant (arctan(0) = 0), so friction cannot move a joint at rest, scalar or batched
    plants = _random_plants(4)
    qd = torch.zeros(4, 2, dtype=torch.float64)
    assert torch.equal(friction_vector(qd, PlantBatch.from_params(plants)), torch.zeros(4, 2, dtype=torch.float64))
    small = torch.tensor([[1e-5, -1e-5]], dtype=torch.float64)
    p = plants[3]  # F is smooth through 0: ≈ (b + 100 cf)·q̇ for |q̇| ≪ 0.01
    slope = torch.tensor([p.b[0] + 100 * p.cf[0], p.b[1] + 100 * p.cf[1]], dtype=torch.float64)
    assert torch.allclose(friction_vector(small, p), slope * small, rtol=1e-5)


def test_plant_batch_check_names_the_bad_column():
    values = PlantBatch.from_params(_random_plants(2)).values.clone()
    values[1, PLANT_VECTOR_FIELDS.index("m2")] = 0.0
    with pytest.raises(ValueError, match=r"m2 must be a finite number > 0.*\(1,\)"):
        PlantBatch(values).check()
    values = PlantBatch.from_params(_random_plants(2)).values.clone()
    values[0, PLANT_VECTOR_FIELDS.index("cf1")] = -0.1
    with pytest.raises(ValueError, match="cf1 must be a finite number >= 0"):
        PlantBatch(values).check()
    with pytest.raises(ValueError, match="torque_gain must be > 0"):
        PlantParams.from_preset("design_C.1/model_1.0", torque_gain=0.0)
    with pytest.raises(ValueError, match="one torque limit"):
        other_limit = PlantParams.from_preset("design_C.1/model_1.0", torque_limit=(1.0, 1.0))
        PlantBatch.from_params([other_limit, *_random_plants(1)])


# ------------------------------------------------------------------------------- the step's layout (bit for bit)
def _rk4_by_components(x: torch.Tensor, tau: torch.Tensor, p: PlantParams, dt: float) -> torch.Tensor:
    """RK4 written per state component with Python-float constants (the plain form of the formulas)."""
    from areapo_torchrl.envs.dynamics import joint_accelerations

    q1, q2, w1, w2 = x.unbind(-1)
    tau1, tau2 = clip_torque(tau, p).unbind(-1)

    def f(dq1, dq2, dw1, dw2, h):
        v1, v2 = w1 + h * dw1, w2 + h * dw2
        return (v1, v2, *joint_accelerations(q1 + h * dq1, q2 + h * dq2, v1, v2, tau1, tau2, p))

    k1 = (w1, w2, *joint_accelerations(q1, q2, w1, w2, tau1, tau2, p))
    k2 = f(*k1, 0.5 * dt)
    k3 = f(*k2, 0.5 * dt)
    k4 = f(*k3, dt)
    k = tuple((a + 2 * (b + c) + d) / 6 for a, b, c, d in zip(k1, k2, k3, k4))
    return torch.stack(tuple(xi + dt * dxi for xi, dxi in zip((q1, q2, w1, w2), k)), -1)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("batch", [1, 37, 64, 100])
@pytest.mark.parametrize("preset", ["design_C.1/model_1.1", "design_C.1/model_1.0"])
def test_step_is_bit_for_bit_the_per_component_formula(dtype, batch, preset):
    # step() runs on the state's rows [4, B] with 0-dim tensor constants; every entry must still round as the
    # per-component formula does (batch sizes with and without a SIMD remainder)
    plant = PlantParams.from_preset(preset)
    g = torch.Generator().manual_seed(batch)
    x = (torch.randn(batch, 4, generator=g) * torch.tensor([3.0, 3.0, 10.0, 10.0])).to(dtype)
    tau = (torch.randn(batch, 2, generator=g) * 8).to(dtype)
    out = step(x, tau, plant, 0.01)
    assert out.is_contiguous() and out.shape == x.shape
    assert torch.equal(out, _rk4_by_components(x, tau, plant, 0.01))


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_substeps_are_chained_steps_bit_for_bit(integrator):
    plants = _random_plants(4)
    x = torch.randn(4, 4, generator=torch.Generator().manual_seed(2)) * 3
    tau = torch.randn(4, 2, generator=torch.Generator().manual_seed(3)) * 4
    for plant in (plants[0], PlantBatch.from_params(plants, dtype=torch.float32)):
        chained = x
        for _ in range(5):
            chained = step(chained, tau, plant, 0.01 / 5, integrator)
        assert torch.equal(step(x, tau, plant, 0.01, integrator, substeps=5), chained)
    with pytest.raises(ValueError, match="substeps must be a positive integer, got 0"):
        step(x, tau, plants[0], 0.01, substeps=0)


def _plant_batch(n: int, shape: tuple[int, ...], dtype: torch.dtype) -> PlantBatch:
    batch = PlantBatch.from_params(_random_plants(n), dtype=dtype)
    return PlantBatch(batch.values.reshape(*shape, -1), batch.torque_limit)


def _torch_path_step(monkeypatch, *args, **kwargs) -> torch.Tensor:
    """``step`` with the numpy path switched off (the pure torch operations)."""
    from areapo_torchrl.envs import dynamics

    with monkeypatch.context() as m:
        m.setattr(dynamics, "NUMPY_MAX_ROWS", 0)
        return step(*args, **kwargs)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("shape", [(1,), (37,), (64,), (4099,), (3, 7)])
@pytest.mark.parametrize(
    "plant_kind, integrator, substeps",
    [("icra", "rk4", 1), ("hardware", "rk4", 5), ("gain", "euler", 1), ("batch", "rk4", 5), ("batch", "euler", 1)],
)
def test_numpy_path_is_the_torch_path_bit_for_bit(monkeypatch, dtype, shape, plant_kind, integrator, substeps):
    # small CPU batches run the arithmetic in numpy (sin/cos/arctan by torch): the same IEEE operations in the
    # same order, so every bit must agree with the torch operations
    n = math.prod(shape)
    plant = {
        "icra": ICRA_PLANT,
        "hardware": PlantParams.from_preset("design_C.1/model_1.0"),
        "gain": PlantParams.from_preset("design_C.1/model_1.0", torque_gain=0.9),
        "batch": _plant_batch(n, shape, dtype) if plant_kind == "batch" else None,
    }[plant_kind]
    g = torch.Generator().manual_seed(n)
    x = (torch.randn(*shape, 4, generator=g) * torch.tensor([3.0, 3.0, 10.0, 10.0])).to(dtype)
    tau = (torch.randn(*shape, 2, generator=g) * 8).to(dtype)
    out = step(x, tau, plant, 0.01, integrator, substeps)
    assert out.shape == x.shape and out.dtype == dtype and out.is_contiguous()
    assert torch.equal(out, _torch_path_step(monkeypatch, x, tau, plant, 0.01, integrator, substeps))


def test_numpy_path_keeps_non_finite_states_silent_and_gradients_on_the_torch_path(monkeypatch, recwarn):
    x = torch.tensor([[0.1, 0.2, 0.0, 0.0], [float("nan"), 0.0, 0.0, 0.0], [0.0, 0.0, float("inf"), 1e38]])
    tau = torch.zeros(3, 2)
    out = step(x, tau, ICRA_PLANT, 0.01)
    expected = _torch_path_step(monkeypatch, x, tau, ICRA_PLANT, 0.01)
    torch.testing.assert_close(out, expected, rtol=0, atol=0, equal_nan=True)
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]  # numpy's overflow warnings are off
    # a state that autograd must see takes the torch operations
    x = torch.randn(5, 4, dtype=torch.float64, requires_grad=True)
    step(x, torch.ones(5, 2, dtype=torch.float64), ICRA_PLANT, 0.01).sum().backward()
    assert x.grad is not None and torch.isfinite(x.grad).all()
