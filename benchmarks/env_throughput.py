"""Env throughput: steps/s of the batched torchrl double pendulum vs a single-trajectory numpy RK4 loop.

Measures, at batch 1, 64, 4096 and 65536, float32 and float64, eager and compiled:

* ``env``: ``make_training_env(...).rollout(T, break_when_any_done=False)`` with the training transforms
  (Gaussian reset, encoding, velocity scaling, reward, Bernoulli truncation, running normalisation,
  InitTracker) and uniform random actions from the action spec; steps/s = batch·T / wall time;
  compiled = ``compile_dynamics=True``;
* ``kernel``: the raw plant step :func:`areapo_torchrl.envs.dynamics.step` (clip, RK4), eager or under
  ``torch.compile``; steps/s = batch / time per call;
* ``kernel-colmajor`` (compiled only): the same compiled step fed column-major inputs ``[4, B]`` (the
  transposing copies included), which is how ``compile_dynamics=True`` runs it (inductor vectorises only
  contiguous loads);
* ``torchrl-floor`` (eager only): the same ``rollout`` of a no-op env with the training env's specs and keys,
  the same number of (no-op) transforms and the same reset frequency (done ~ Bernoulli(p_trunc) per env and
  step): torchrl's and tensordict's fixed cost per step, which no change to our env or transforms can remove;
* ``env / floor`` (float32, batch 64 and 4096, eager and compiled): the env and the torchrl floor measured
  alternately, and the median of the per-round ratios ``floor_share_b{B}_f32[_compiled]`` (env steps/s over floor
  steps/s; target >= 0.5);
* ``hw-fixed`` / ``hw-random`` (eager, float32, batch 64 and 4096): the hardware-stage env (``env=hardware2025``:
  model 1.0 plant, one action per joint, velocity limit, 5 substeps, and with ``--substeps 1``) with one fixed plant,
  and the same env with per-env plants redrawn at every reset (``randomization="robustness_2025"``:
  ``PlantRandomization`` + ``DoublePendulumEnv(per_env_params=True)``), measured alternately;
  ``random_over_fixed_b{B}[_s{n}]`` = step time of the randomised env / the fixed one (target <= 1.3);
* ``dist-off`` / ``dist-on`` (eager, float32, batch 64 and 4096): the training env at p_trunc 0.01 without and with
  disturbance resets (``disturbance_reset=0.5``, ``sim_2025``'s push), measured alternately;
  ``disturbance_over_off_b{B}`` = step time with them / without;
* ``burst-eager`` / ``burst-compiled`` (float32, 1 and 4 rows): one ``hardware_2025`` disturbance burst (1 s of the
  reset PID: 100 control steps of the hardware plant's 5 substeps at 0.01 s), :func:`disturbance_burst` eager and
  with ``compile=True`` (what ``compile_dynamics=True`` runs); seconds per burst, the compile time of the first
  calls, and ``burst_eager_over_compiled_r{R}`` = eager time / compiled time;
* ``plant-torch`` / ``plant-numpy`` (eager, float32, batch 64 and 4096): the training env, the hardware env (5
  substeps) and the training env with disturbance resets, with the plant step's arithmetic in torch
  (``dynamics.NUMPY_MAX_ROWS = 0``) and in numpy (the default on CPU), measured alternately;
  ``numpy_over_torch_b{B}[_hw|_dist]`` = step time numpy / torch;
* ``baseline``: one trajectory of the same plant in plain numpy, written like the official RealAIGym
  ``DoublePendulumPlant.forward_dynamics`` + ``Simulator.runge_integrator`` (``np.linalg.inv(M)``, RK4,
  dt = 0.01).

Runs with 1 torch thread unless ``--threads`` says otherwise (on a shared 2-core machine, 2 threads
oversubscribe and are slower).

Each figure is the median over repeats. The last stdout line is one JSON object (keys
``steps_per_s_b{B}_{f32,f64}[_compiled]``, ``kernel_steps_per_s_b{B}_{f32,f64}[_compiled]``,
``kernel_colmajor_steps_per_s_b{B}_{f32,f64}_compiled``, ``floor_steps_per_s_b{B}_{f32,f64}``,
``baseline_steps_per_s``, ``ratio`` = ``steps_per_s_b4096_f32 / baseline_steps_per_s``, ``ratio_compiled``, and
``floor_share_b{64,4096}_f32[_compiled]`` = env steps/s over torchrl-floor steps/s, i.e. the share of the env's
step time that the torchrl floor takes, from the alternating ``env / floor`` rows).

    python benchmarks/env_throughput.py            # full run (a few minutes, most of it compiling)
    python benchmarks/env_throughput.py --quick    # batch 64 and 4096, float32, fewer repeats
    python benchmarks/env_throughput.py --randomization-only   # only the hw-fixed / hw-random rows
    python benchmarks/env_throughput.py --floor-only [--no-compile]   # only the env / torchrl-floor rows
    python benchmarks/env_throughput.py --disturbance-only   # only the dist-off / dist-on rows
    python benchmarks/env_throughput.py --numpy-path-only    # only the plant-torch / plant-numpy rows
    python benchmarks/env_throughput.py --burst-only         # only the burst-eager / burst-compiled rows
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
from tensordict import TensorDictBase
from torchrl.envs import Compose, EnvBase, Transform, TransformedEnv

from areapo_torchrl.compile_once import compile_once
from areapo_torchrl.envs import PlantParams, dynamics, make_training_env
from areapo_torchrl.envs.double_pendulum import ACTUATED_JOINTS
from areapo_torchrl.envs.dynamics import step
from areapo_torchrl.evaluation import get_protocol
from areapo_torchrl.transforms import P_TRUNC_ICRA2025, disturbance_burst

DT = 0.01  # the training step
DTYPES = {"f32": torch.float32, "f64": torch.float64}
KEY_PREFIX = {"env": "", "kernel": "kernel_", "kernel-colmajor": "kernel_colmajor_", "torchrl-floor": "floor_"}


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
def step_of_columns(state_t: torch.Tensor, torque_t: torch.Tensor, plant: PlantParams, dt: float) -> torch.Tensor:
    """``dynamics.step`` on column-major inputs [4, B], [2, B] (what ``compile_dynamics`` runs, compiled)."""
    return step(state_t.T, torque_t.T, plant, dt)


def kernel_rate(
    plant: PlantParams, batch: int, dtype: torch.dtype, compiled: bool, repeats: int, column_major: bool = False
) -> float:
    """Steps/s of ``dynamics.step`` (torque clip + RK4) on a fixed batch of states and torques.

    ``column_major``: compiled, fed with ``state.T.contiguous()`` / ``torque.T.contiguous()`` made in every call
    (their cost included), as ``DoublePendulumEnv(compile_dynamics=True)`` does.
    """
    gen = torch.Generator().manual_seed(0)
    state = torch.randn(batch, 4, generator=gen, dtype=dtype)
    torque = torch.rand(batch, 2, generator=gen, dtype=dtype) * 16 - 8
    if column_major:
        kernel = compile_once(step_of_columns)

        def fn(x: torch.Tensor, u: torch.Tensor, p: PlantParams, dt: float) -> torch.Tensor:
            return kernel(x.T.contiguous(), u.T.contiguous(), p, dt)

    else:
        fn = compile_once(step) if compiled else step
    for _ in range(3):
        fn(state, torque, plant, DT)
    calls = max(3, min(200, 400_000 // batch))

    def run() -> float:
        start = time.perf_counter()
        for _ in range(calls):
            fn(state, torque, plant, DT)
        return batch * calls / (time.perf_counter() - start)

    return median_rate(run, repeats)


# ----------------------------------------------------------------------------------------------- env
def rollout_rate(env: EnvBase, batch: int, repeats: int) -> float:
    """Steps/s of ``env.rollout(T, break_when_any_done=False)`` with random actions (after a warm-up)."""
    env.rollout(3, break_when_any_done=False)  # warm-up (and compilation)
    steps = max(3, min(100, 200_000 // batch))

    def run() -> float:
        start = time.perf_counter()
        env.rollout(steps, break_when_any_done=False)
        return batch * steps / (time.perf_counter() - start)

    return median_rate(run, repeats)


def env_rate(robot: str, batch: int, dtype: torch.dtype, compiled: bool, repeats: int) -> float:
    env = make_training_env(robot, batch, dtype=dtype, compile_dynamics=compiled, seed=0)
    return rollout_rate(env, batch, repeats)


class NoOpEnv(EnvBase):
    """Specs and keys of ``like``; a step returns fixed data with the done flags of a cycle of Bernoulli(p) draws."""

    batch_locked = True

    def __init__(self, like: EnvBase, p: float, cycle: int = 64):
        super().__init__(batch_size=like.batch_size, device=like.device)
        for name in ("full_observation_spec", "full_action_spec", "full_reward_spec", "full_done_spec"):
            setattr(self, name, getattr(like, name).clone())
        self.full_state_spec = like.full_state_spec.clone()
        self._reset_data = like.reset().exclude("_reset")
        self._next_data = like.rollout(1, break_when_any_done=False)[..., 0]["next"]
        gen = torch.Generator().manual_seed(0)
        self._dones = [torch.rand((*like.batch_size, 1), generator=gen) < p for _ in range(cycle)]
        self._count = 0

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        done = self._dones[self._count % len(self._dones)]
        self._count += 1
        return self._next_data.copy().update({"done": done, "truncated": done})

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        return self._reset_data.copy()

    def _set_seed(self, seed: int | None) -> None:
        pass


class NoOpTransform(Transform):
    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return tensordict_reset


def floor_rate(robot: str, batch: int, dtype: torch.dtype, repeats: int) -> float:
    """Steps/s of the torchrl floor: a no-op env and as many no-op transforms as the training env has."""
    like = make_training_env(robot, batch, dtype=dtype, seed=0)
    transforms = Compose(*(NoOpTransform() for _ in like.transform))
    return rollout_rate(TransformedEnv(NoOpEnv(like, P_TRUNC_ICRA2025), transforms), batch, repeats)


def floor_shares(robot: str, batch: int, compiled: bool, repeats: int) -> tuple[float, float, float]:
    """(env steps/s, floor steps/s, median of the per-round ratios env/floor), the env (float32, training
    transforms; ``compile_dynamics=compiled``) and the torchrl floor measured alternately, so that both see the
    same (shared, noisy) machine."""
    env = make_training_env(robot, batch, compile_dynamics=compiled, seed=0)
    floor = TransformedEnv(NoOpEnv(env, P_TRUNC_ICRA2025), Compose(*(NoOpTransform() for _ in env.transform)))
    steps = max(3, min(100, 200_000 // batch))
    for e in (env, floor):
        e.rollout(3, break_when_any_done=False)  # warm-up (and compilation)
    rates: list[list[float]] = [[], []]
    for _ in range(repeats):
        for i, e in enumerate((env, floor)):
            start = time.perf_counter()
            e.rollout(steps, break_when_any_done=False)
            rates[i].append(batch * steps / (time.perf_counter() - start))
    ratios = [a / b for a, b in zip(*rates)]
    return statistics.median(rates[0]), statistics.median(rates[1]), statistics.median(ratios)


def report_floor_shares(robot: str, modes: tuple[bool, ...], repeats: int, results: dict) -> None:
    """The env / torchrl-floor rows at batch 64 and 4096, float32 (target >= 0.5)."""
    for compiled in modes:
        tag = "_compiled" if compiled else ""
        for batch in (64, 4096):
            try:
                env, floor, share = floor_shares(robot, batch, compiled, repeats)
            except Exception as err:  # e.g. no C++ compiler for torch.compile
                print(f"env / floor b{batch}{tag}: failed: {type(err).__name__}: {err}")
                continue
            results[f"floor_share_b{batch}_f32{tag}"] = share
            mode = "compiled" if compiled else "eager"
            print(
                f"{'env / floor':<16}{batch:>7} {'f32':>5} {mode:>9} {share:>15.3f}   "
                f"({env:,.0f} / {floor:,.0f} steps/s, alternating; target >= 0.5)",
                flush=True,
            )


def hardware_env(robot: str, batch: int, substeps: int, randomized: bool) -> EnvBase:
    """The ``env=hardware2025`` training env (fixed plant, or per-env plants drawn at every reset)."""
    return make_training_env(
        robot,
        batch,
        plant="design_C.1/model_1.0",
        substeps=substeps,
        passive_torque_limit=0.5,
        velocity_limit=20.0,
        velocity_limit_penalty=10.0,
        encoding="trig",
        max_velocity=20.0,
        p_trunc=0.01,
        randomization="robustness_2025" if randomized else None,
        seed=0,
    )


def alternating_rates(
    envs: list[EnvBase], batch: int, repeats: int, setups: list[Callable[[], None]] | None = None
) -> list[float]:
    """Steps/s of each env's rollout, the envs measured in turn within each repeat (medians): on a shared machine
    the load then changes the rates alike, which a ratio of them cancels. ``setups[i]()`` runs before each
    measurement of ``envs[i]`` (e.g. to switch a module setting)."""
    steps = max(3, min(100, 200_000 // batch))
    rates: list[list[float]] = [[] for _ in envs]
    setups = setups or [lambda: None] * len(envs)
    for setup, env in zip(setups, envs):
        setup()
        env.rollout(3, break_when_any_done=False)
    for _ in range(repeats):
        for i, env in enumerate(envs):
            setups[i]()
            start = time.perf_counter()
            env.rollout(steps, break_when_any_done=False)
            rates[i].append(batch * steps / (time.perf_counter() - start))
    return [statistics.median(r) for r in rates]


def randomization_rates(robot: str, batch: int, substeps: int, repeats: int) -> tuple[float, float]:
    """Steps/s of the fixed-plant and the randomised hardware env, measured alternately (medians)."""
    fixed, randomized = alternating_rates(
        [hardware_env(robot, batch, substeps, randomized) for randomized in (False, True)], batch, repeats
    )
    return fixed, randomized


def report_randomization(robot: str, repeats: int, results: dict) -> None:
    """The hw-fixed / hw-random rows (float32, eager) and their step-time ratios."""
    for substeps in (5, 1):
        tag = "" if substeps == 5 else f"_s{substeps}"
        for batch in (64, 4096):
            fixed, randomized = randomization_rates(robot, batch, substeps, repeats)
            ratio = fixed / randomized
            results[f"hw_fixed_steps_per_s_b{batch}{tag}"] = fixed
            results[f"hw_random_steps_per_s_b{batch}{tag}"] = randomized
            results[f"random_over_fixed_b{batch}{tag}"] = ratio
            for what, rate in (("hw-fixed", fixed), ("hw-random", randomized)):
                print(f"{what:<16}{batch:>7} {'f32':>5} {'eager':>9} {rate:>15,.0f}   substeps {substeps}", flush=True)
            print(f"{'':<16}{batch:>7} randomised / fixed step time {ratio:.3f} (target <= 1.3)", flush=True)


def report_disturbance(robot: str, repeats: int, results: dict) -> None:
    """The dist-off / dist-on rows (float32, eager): the training env at p_trunc 0.01 (the one-run presets' last
    value) without and with disturbance resets at p = 0.5 (``sim_2025``'s push: 20 plant steps per burst)."""
    push = get_protocol("sim_2025").reset_push()
    for batch in (64, 4096):
        envs = [
            make_training_env(robot, batch, p_trunc=0.01, disturbance_reset=p, disturbance_push=push, seed=0)
            for p in (0.0, 0.5)
        ]
        off, on = alternating_rates(envs, batch, repeats)
        results[f"disturbance_off_steps_per_s_b{batch}"] = off
        results[f"disturbance_on_steps_per_s_b{batch}"] = on
        results[f"disturbance_over_off_b{batch}"] = off / on
        for what, rate in (("dist-off", off), ("dist-on", on)):
            print(f"{what:<16}{batch:>7} {'f32':>5} {'eager':>9} {rate:>15,.0f}   p_trunc 0.01", flush=True)
        print(f"{'':<16}{batch:>7} disturbance resets p = 0.5 / none, step time {off / on:.3f}", flush=True)


def report_burst(repeats: int, results: dict) -> None:
    """The burst-eager / burst-compiled rows: one ``hardware_2025`` disturbance burst on the hardware plant (float32,
    at 1 and 4 rows), eager and compiled, medians over ``repeats``; the compiled kernel's first calls (its compile
    time, reported) are not in the median."""
    plant = PlantParams.from_preset("design_C.1/model_1.0")
    gains, n_steps = get_protocol("hardware_2025").reset_push().at(DT)

    def burst(rows: int, compile: bool) -> float:
        state, target = torch.zeros(rows, 4), torch.full((rows, 2), 2.0)  # from hanging at rest towards q* = (2, 2)
        start = time.perf_counter()
        disturbance_burst(state, target, plant, plant, gains, DT, n_steps, "rk4", 5, compile=compile)
        return time.perf_counter() - start

    for rows in (1, 4):
        first = burst(rows, True)
        eager = statistics.median(burst(rows, False) for _ in range(repeats))
        compiled = statistics.median(burst(rows, True) for _ in range(repeats))
        results[f"burst_eager_s_r{rows}"], results[f"burst_compiled_s_r{rows}"] = eager, compiled
        results[f"burst_eager_over_compiled_r{rows}"] = eager / compiled
        print(f"{'burst-eager':<16}{rows:>7} {'f32':>5} {'eager':>9} {eager * 1e3:>12.1f} ms   hardware_2025 push")
        print(
            f"{'burst-compiled':<16}{rows:>7} {'f32':>5} {'compiled':>9} {compiled * 1e3:>12.1f} ms   "
            f"(first call {first:.1f} s), eager / compiled {eager / compiled:.1f}",
            flush=True,
        )


def report_numpy_path(robot: str, repeats: int, results: dict) -> None:
    """The plant-torch / plant-numpy rows (float32, eager): the training env (ICRA plant), the hardware env (model
    1.0, 5 substeps) and the training env with disturbance resets (p_trunc 0.01, p = 0.5: a 20-step burst on the
    pushed rows), with ``dynamics.step_clipped``'s arithmetic in torch (``NUMPY_MAX_ROWS = 0``) and in numpy (the
    default on CPU), measured alternately; ``numpy_over_torch_b{B}[_hw|_dist]`` = step time numpy / torch."""
    default = dynamics.NUMPY_MAX_ROWS

    def use(rows: int) -> Callable[[], None]:
        return lambda: setattr(dynamics, "NUMPY_MAX_ROWS", rows)

    try:
        push = get_protocol("sim_2025").reset_push()
        for tag, make, plant in (
            ("", lambda b: make_training_env(robot, b, seed=0), "ICRA plant"),
            ("_hw", lambda b: hardware_env(robot, b, 5, False), "hardware plant, 5 substeps"),
            (
                "_dist",
                lambda b: make_training_env(robot, b, p_trunc=0.01, disturbance_reset=0.5, disturbance_push=push),
                "ICRA plant, disturbance resets p = 0.5",
            ),
        ):
            for batch in (64, 4096):
                env = make(batch)
                torch_rate, numpy_rate = alternating_rates([env, env], batch, repeats, [use(0), use(default)])
                results[f"plant_torch_steps_per_s_b{batch}{tag}"] = torch_rate
                results[f"plant_numpy_steps_per_s_b{batch}{tag}"] = numpy_rate
                results[f"numpy_over_torch_b{batch}{tag}"] = ratio = torch_rate / numpy_rate
                for what, rate in (("plant-torch", torch_rate), ("plant-numpy", numpy_rate)):
                    print(f"{what:<16}{batch:>7} {'f32':>5} {'eager':>9} {rate:>15,.0f}   {plant}", flush=True)
                print(f"{'':<16}{batch:>7} numpy / torch plant arithmetic, step time {ratio:.3f}", flush=True)
    finally:
        dynamics.NUMPY_MAX_ROWS = default


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="batch 64 and 4096, float32 only, 3 repeats")
    parser.add_argument("--robot", default="acrobot", choices=sorted(ACTUATED_JOINTS))
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--no-compile", action="store_true", help="skip the compiled variants")
    parser.add_argument("--repeats", type=int, default=None, help="repeats per figure (default 5; quick: 3)")
    parser.add_argument(
        "--randomization-only", action="store_true", help="only the hw-fixed / hw-random rows (domain randomisation)"
    )
    parser.add_argument("--floor-only", action="store_true", help="only the env / torchrl-floor rows (batch 64, 4096)")
    parser.add_argument("--disturbance-only", action="store_true", help="only the dist-off / dist-on rows")
    parser.add_argument("--numpy-path-only", action="store_true", help="only the plant-torch / plant-numpy rows")
    parser.add_argument("--burst-only", action="store_true", help="only the burst-eager / burst-compiled rows")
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
    only = {  # --<name>-only: that report alone
        "randomization_only": lambda: report_randomization(args.robot, repeats, results),
        "floor_only": lambda: report_floor_shares(args.robot, modes, repeats, results),
        "disturbance_only": lambda: report_disturbance(args.robot, repeats, results),
        "numpy_path_only": lambda: report_numpy_path(args.robot, repeats, results),
        "burst_only": lambda: report_burst(repeats, results),
    }
    for flag, report in only.items():
        if getattr(args, flag):
            report()
            print(json.dumps({**results, "threads": torch.get_num_threads(), "repeats": repeats}))
            return
    base = numpy_baseline(plant, 300 if args.quick else 1000, repeats)
    results["baseline_steps_per_s"] = base
    print(f"{'baseline numpy RK4, 1 trajectory':<44} {base:>14,.0f} steps/s")
    print(f"{'what':<16}{'batch':>7} {'dtype':>5} {'mode':>9} {'steps/s':>15} {'x baseline':>11}")
    for mode in modes:
        tag = "_compiled" if mode else ""
        for name, dtype in dtypes.items():
            for batch in batches:
                measures = {
                    "kernel": functools.partial(kernel_rate, plant, batch, dtype, mode, repeats),
                    "env": functools.partial(env_rate, args.robot, batch, dtype, mode, repeats),
                }
                if mode:
                    measures["kernel-colmajor"] = functools.partial(
                        kernel_rate, plant, batch, dtype, True, repeats, True
                    )
                else:
                    measures["torchrl-floor"] = functools.partial(floor_rate, args.robot, batch, dtype, repeats)
                for what, measure in measures.items():
                    label = f"{what:<16}{batch:>7} {name:>5} {'compiled' if mode else 'eager':>9}"
                    try:
                        rate = measure()
                    except Exception as err:  # e.g. no C++ compiler for torch.compile
                        print(f"{label}   failed: {type(err).__name__}: {err}")
                        continue
                    prefix = KEY_PREFIX[what]
                    results[f"{prefix}steps_per_s_b{batch}_{name}{tag}"] = rate
                    print(f"{label} {rate:>15,.0f} {rate / base:>10,.0f}x", flush=True)
    for tag in ("", "_compiled"):
        if f"steps_per_s_b4096_f32{tag}" in results:
            results[f"ratio{tag}"] = results[f"steps_per_s_b4096_f32{tag}"] / base
    report_floor_shares(args.robot, modes, repeats, results)
    report_randomization(args.robot, repeats, results)
    report_disturbance(args.robot, repeats, results)
    report_numpy_path(args.robot, repeats, results)
    if not args.no_compile:
        report_burst(repeats, results)
    results["threads"] = torch.get_num_threads()
    results["repeats"] = repeats
    print(json.dumps(results))


if __name__ == "__main__":
    main()
