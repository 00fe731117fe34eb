"""Env throughput: steps/s of the batched torchrl double pendulum vs a single-trajectory numpy RK4 loop.

Measures, at batch 1, 64, 4096 and 65536, float32 and float64, eager and compiled (``compile_dynamics=True``):

* ``env``: ``make_training_env(...).rollout(T, break_when_any_done=False)`` with the training transforms
  (Gaussian reset, encoding, velocity scaling, reward, Bernoulli truncation, running normalisation,
  InitTracker) and uniform random actions from the action spec; steps/s = batch·T / wall time;
* ``kernel``: the raw plant step :func:`areapo_torchrl.envs.double_pendulum.advance` (torque map, clip, RK4
  step of ``dynamics.step``, finiteness test), steps/s = batch / time per call;
* ``soa-proposal`` (with ``--proposal``): the same RK4 step written on unbound columns (no 2×2 matrices), a
  speed-up proposed for ``dynamics.py`` (checked against ``dynamics.step`` before timing);
* ``baseline``: one trajectory of the same plant in plain numpy, written like the official RealAIGym
  ``DoublePendulumPlant.forward_dynamics`` + ``Simulator.runge_integrator`` (``np.linalg.inv(M)``, RK4,
  dt = 0.01).

Runs with 1 torch thread unless ``--threads`` says otherwise (on a shared 2-core machine, 2 threads
oversubscribe and are slower).

Each figure is the median over repeats. The last stdout line is one JSON object (keys
``steps_per_s_b{B}_{f32,f64}[_compiled]``, ``kernel_steps_per_s_b{B}_{f32,f64}[_compiled]``,
``baseline_steps_per_s``, ``ratio`` = ``steps_per_s_b4096_f32 / baseline_steps_per_s``, ``ratio_compiled``).

    python benchmarks/env_throughput.py            # full run (a few minutes, most of it compiling)
    python benchmarks/env_throughput.py --quick    # batch 64 and 4096, float32, fewer repeats
"""

from __future__ import annotations

import argparse
import functools
import json
import platform
import statistics
import time
from collections.abc import Callable

import numpy as np
import torch

from areapo_torchrl.envs import PlantParams, make_training_env
from areapo_torchrl.envs.double_pendulum import ACTUATED_JOINTS, advance, compiled_advance
from areapo_torchrl.envs.dynamics import step

DT = 0.01  # the training step
DTYPES = {"f32": torch.float32, "f64": torch.float64}


def median_rate(run: Callable[[], float], repeats: int) -> float:
    """Median of ``repeats`` calls of ``run`` (each returns a rate)."""
    return statistics.median(run() for _ in range(repeats))


# ------------------------------------------------------------------------------------------ baseline
def numpy_baseline(plant: PlantParams, steps: int, repeats: int) -> float:
    """Steps/s of one trajectory, official-style numpy plant (matrices, ``np.linalg.inv``) and RK4 loop."""
    (m1, m2), (l1, _), (r1, r2), (i1, i2) = plant.m, plant.l, plant.r, plant.I
    ir, gr, g = plant.Ir, plant.gr, plant.g
    b, cf, limit = np.array(plant.b), np.array(plant.cf), np.array(plant.torque_limit)
    actuation = np.eye(2)

    def rhs(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        q, qd = x[:2], x[2:]
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        mass = np.array(
            [
                [
                    i1 + i2 + m2 * l1**2 + 2 * m2 * l1 * r2 * c2 + gr**2 * ir + ir,
                    i2 + m2 * l1 * r2 * c2 - gr * ir,
                ],
                [i2 + m2 * l1 * r2 * c2 - gr * ir, i2 + gr**2 * ir],
            ]
        )
        h = m2 * l1 * r2 * s2
        coriolis = np.array([[-2 * h * qd[1], -h * qd[1]], [h * qd[0], 0.0]])
        s1, s12 = np.sin(q[0]), np.sin(q[0] + q[1])
        gravity = np.array([-m1 * g * r1 * s1 - m2 * g * (l1 * s1 + r2 * s12), -m2 * g * r2 * s12])
        friction = b * qd + cf * np.arctan(100 * qd)
        qdd = np.dot(np.linalg.inv(mass), np.dot(actuation, u) - np.dot(coriolis, qd) + gravity - friction)
        return np.concatenate((qd, qdd))

    def run() -> float:
        x, u = np.array([0.1, 0.0, 0.0, 0.0]), np.array([0.0, 1.0])
        start = time.perf_counter()
        for _ in range(steps):
            tau = np.clip(u, -limit, limit)
            k1 = rhs(x, tau)
            k2 = rhs(x + 0.5 * DT * k1, tau)
            k3 = rhs(x + 0.5 * DT * k2, tau)
            k4 = rhs(x + DT * k3, tau)
            x = x + DT * (k1 + 2 * (k2 + k3) + k4) / 6
        return steps / (time.perf_counter() - start)

    return median_rate(run, repeats)


# -------------------------------------------------------------------------------------------- kernel
def kernel_rate(robot: str, plant: PlantParams, batch: int, dtype: torch.dtype, compiled: bool, repeats: int) -> float:
    gen = torch.Generator().manual_seed(0)
    state = torch.randn(batch, 4, generator=gen, dtype=dtype)
    k = len(ACTUATED_JOINTS[robot])
    action = torch.rand(batch, k, generator=gen, dtype=dtype) * 2 - 1
    s = torch.zeros(k, 2, dtype=dtype)
    for row, joint in enumerate(ACTUATED_JOINTS[robot]):
        s[row, joint] = plant.torque_limit[joint]
    fn = compiled_advance() if compiled else advance
    for _ in range(3):
        fn(state, action, s, plant, DT, "rk4")
    calls = max(3, min(200, 400_000 // batch))

    def run() -> float:
        start = time.perf_counter()
        for _ in range(calls):
            fn(state, action, s, plant, DT, "rk4")
        return batch * calls / (time.perf_counter() - start)

    return median_rate(run, repeats)


def proposed_soa_step(state: torch.Tensor, torque: torch.Tensor, p: PlantParams, dt: float) -> torch.Tensor:
    """``dynamics.step`` (RK4, frictionless plants only) on unbound columns: ~25 elementwise ops per f(x)."""
    if p.b != (0.0, 0.0) or p.cf != (0.0, 0.0):
        raise ValueError("the prototype covers frictionless plants only")
    (m1, m2), (l1, _), (r1, r2), (i1, i2) = p.m, p.l, p.r, p.I
    a0, b0 = i1 + i2 + m2 * l1**2 + p.gr**2 * p.Ir + p.Ir, m2 * l1 * r2
    c0, d0 = i2 - p.gr * p.Ir, i2 + p.gr**2 * p.Ir
    g1, g2 = (m1 * r1 + m2 * l1) * p.g, m2 * p.g * r2
    t1 = torque[..., 0].clamp(-p.torque_limit[0], p.torque_limit[0])
    t2 = torque[..., 1].clamp(-p.torque_limit[1], p.torque_limit[1])

    def f(q1, q2, w1, w2):
        c2, h = torch.cos(q2), b0 * torch.sin(q2)
        s12 = torch.sin(q1 + q2)
        m11, m12 = a0 + 2 * b0 * c2, c0 + b0 * c2
        u1 = t1 + h * w2 * (2 * w1 + w2) - g1 * torch.sin(q1) - g2 * s12
        u2 = t2 - h * w1 * w1 - g2 * s12
        det = m11 * d0 - m12 * m12
        return (d0 * u1 - m12 * u2) / det, (m11 * u2 - m12 * u1) / det

    q1, q2, w1, w2 = state.unbind(-1)
    h = 0.5 * dt
    a1, b1 = f(q1, q2, w1, w2)
    w1b, w2b = w1 + h * a1, w2 + h * b1
    a2, b2 = f(q1 + h * w1, q2 + h * w2, w1b, w2b)
    w1c, w2c = w1 + h * a2, w2 + h * b2
    a3, b3 = f(q1 + h * w1b, q2 + h * w2b, w1c, w2c)
    w1d, w2d = w1 + dt * a3, w2 + dt * b3
    a4, b4 = f(q1 + dt * w1c, q2 + dt * w2c, w1d, w2d)
    s = dt / 6
    return torch.stack(
        (
            q1 + s * (w1 + 2 * (w1b + w1c) + w1d),
            q2 + s * (w2 + 2 * (w2b + w2c) + w2d),
            w1 + s * (a1 + 2 * (a2 + a3) + a4),
            w2 + s * (b1 + 2 * (b2 + b3) + b4),
        ),
        -1,
    )


@functools.cache
def compiled_proposal():
    return torch.compile(proposed_soa_step)


def proposal_rate(plant: PlantParams, batch: int, dtype: torch.dtype, compiled: bool, repeats: int) -> float:
    gen = torch.Generator().manual_seed(0)
    state = torch.randn(batch, 4, generator=gen, dtype=dtype)
    torque = torch.rand(batch, 2, generator=gen, dtype=dtype) * 16 - 8
    fn = compiled_proposal() if compiled else proposed_soa_step
    reference = step(state.double(), torque.double(), plant, DT)
    err = (fn(state, torque, plant, DT).double() - reference).abs().max().item()
    if err > (1e-12 if dtype == torch.float64 else 1e-4):
        raise AssertionError(f"the proposal differs from dynamics.step by {err}")
    calls = max(3, min(200, 400_000 // batch))

    def run() -> float:
        start = time.perf_counter()
        for _ in range(calls):
            fn(state, torque, plant, DT)
        return batch * calls / (time.perf_counter() - start)

    return median_rate(run, repeats)


# ----------------------------------------------------------------------------------------------- env
def env_rate(robot: str, batch: int, dtype: torch.dtype, compiled: bool, repeats: int) -> float:
    env = make_training_env(robot, batch, dtype=dtype, compile_dynamics=compiled, seed=0)
    env.rollout(3, break_when_any_done=False)  # warm-up (and compilation)
    steps = max(3, min(100, 200_000 // batch))

    def run() -> float:
        start = time.perf_counter()
        env.rollout(steps, break_when_any_done=False)
        return batch * steps / (time.perf_counter() - start)

    return median_rate(run, repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="batch 64 and 4096, float32 only, 3 repeats")
    parser.add_argument("--robot", default="acrobot", choices=sorted(ACTUATED_JOINTS))
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--proposal", action="store_true", help="also time the column-wise RK4 prototype")
    parser.add_argument("--no-compile", action="store_true", help="skip the compiled variants")
    parser.add_argument("--repeats", type=int, default=None, help="repeats per figure (default 5; quick: 3)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    repeats = args.repeats or (3 if args.quick else 5)
    batches = (64, 4096) if args.quick else (1, 64, 4096, 65536)
    dtypes = {"f32": torch.float32} if args.quick else DTYPES
    modes = (False,) if args.no_compile else (False, True)
    plant = PlantParams.from_preset("design_C.1/model_1.1")
    torch._dynamo.config.cache_size_limit = max(torch._dynamo.config.cache_size_limit, 32)

    cpu = platform.processor() or platform.machine()
    print(
        f"# torch {torch.__version__}, {torch.get_num_threads()} thread(s), {cpu}, robot={args.robot}, "
        f"dt={DT}, median of {repeats}"
    )
    results: dict[str, float | str | int] = {}
    base = numpy_baseline(plant, 300 if args.quick else 1000, repeats)
    results["baseline_steps_per_s"] = base
    print(f"{'baseline numpy RK4, 1 trajectory':<44} {base:>14,.0f} steps/s")
    print(f"{'what':<14}{'batch':>7} {'dtype':>5} {'mode':>9} {'steps/s':>15} {'x baseline':>11}")
    for mode in modes:
        tag = "_compiled" if mode else ""
        for name, dtype in dtypes.items():
            for batch in batches:
                measures = {
                    "kernel": functools.partial(kernel_rate, args.robot, plant, batch, dtype, mode, repeats),
                    "env": functools.partial(env_rate, args.robot, batch, dtype, mode, repeats),
                }
                if args.proposal:
                    measures["soa-proposal"] = functools.partial(proposal_rate, plant, batch, dtype, mode, repeats)
                for what, measure in measures.items():
                    label = f"{what:<14}{batch:>7} {name:>5} {'compiled' if mode else 'eager':>9}"
                    try:
                        rate = measure()
                    except Exception as err:  # e.g. no C++ compiler for torch.compile
                        print(f"{label}   failed: {type(err).__name__}: {err}")
                        continue
                    prefix = {"env": "", "kernel": "kernel_", "soa-proposal": "proposal_"}[what]
                    results[f"{prefix}steps_per_s_b{batch}_{name}{tag}"] = rate
                    print(f"{label} {rate:>15,.0f} {rate / base:>10,.0f}x", flush=True)
    for tag in ("", "_compiled"):
        if f"steps_per_s_b4096_f32{tag}" in results:
            results[f"ratio{tag}"] = results[f"steps_per_s_b4096_f32{tag}"] / base
    results["threads"] = torch.get_num_threads()
    results["repeats"] = repeats
    print(json.dumps(results))


if __name__ == "__main__":
    main()
