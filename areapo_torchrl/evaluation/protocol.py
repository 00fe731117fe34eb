"""The AI Olympics 2025 evaluation protocols as small frozen presets (docs/realaigym.md#icra-2025-simulation-protocol).

``sim_2025`` is the ICRA 2025 simulation stage (``leaderboard/*/simulation_v3``): the frictionless model_1.1 plant,
RK4 at dt = 0.002 s for 60 s from rest hanging down, 15 random resets of 0.2 s by ``GlobalPolicyTestingControllerV2``
(PID 10/0.1/1.0 with its 0.001 s PID dt, gravity compensation, both joints), no limits.

``hardware_2025`` is the real-robot stage (``experiments/icra_2025``, docs/realaigym.md#hardware-stage) run in
simulation: the model_1.0
plant with motor inertia, damping and Coulomb friction, 10 resets of 1.0 s, PID 2/0/0.3 with the P term clipped to
±3 N m, position/velocity limits (|q| > 3.5π, |q̇| > 20 rad/s) that force a reset and shift the schedule, and the
safety abort of ``run_experiment`` (|q| > 4π or |q̇| > 25 rad/s ends the trial).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from areapo_torchrl.envs.dynamics import PlantParams
from areapo_torchrl.point_pid import PIDGains
from areapo_torchrl.transforms.disturbance_reset import ResetPush

__all__ = ["PROTOCOLS", "Protocol", "get_protocol"]

INF = math.inf


@dataclass(frozen=True)
class Protocol:
    """One evaluation protocol: plant, trial, reset controller (GPTC-V2) and score settings.

    Attributes:
        name: preset name.
        plant: ``PlantParams`` preset of the simulated plant, also used for gravity compensation and the score's FK.
        dt: integration and control step [s] (RK4, zero-order hold).
        t_final: trial length [s]; also GPTC-V2's ``t_max`` that spaces the resets.
        n_disturbances: number of scheduled resets per trial.
        reset_length: how long a reset overrides the policy [s] (the window ends at the first step whose
            accumulated ``reset_timer`` exceeds it).
        kp, ki, kd: PID gains; ``pid_dt`` is the PID's own dt (0.001 s in both stages, against dt = 0.002 s).
        pid_position_limit: clip of the P contribution ``Kp·e`` per joint [N m].
        pid_torque_limit: clip of the PID output ``P + I + D`` per joint [N m] (``mpar_nolim.tl``).
        position_limit, velocity_limit: GPTC-V2's ``pos_limit``/``vel_limit``: a violation forces a reset.
        violation_window: a reset only ends after this many calls without a violation.
        safety_position_limit, safety_velocity_limit: ``run_experiment``'s safety limits: a violation ends the trial.
        height: the goal region is ``y_ee > height·(l1 + l2)``.
        swingup_deadtime: minimum time between two counted swing-ups [s].
        targets_per_disturbance: GPTC-V2 draws ``targets_per_disturbance·n + 1`` reset targets.
    """

    name: str
    plant: str = "design_C.1/model_1.1"
    dt: float = 0.002
    t_final: float = 60.0
    n_disturbances: int = 15
    reset_length: float = 0.2
    kp: float = 10.0
    ki: float = 0.1
    kd: float = 1.0
    pid_dt: float = 0.001
    pid_position_limit: float = INF
    pid_torque_limit: float = 6.0
    position_limit: float = INF
    velocity_limit: float = INF
    violation_window: int = 10
    safety_position_limit: float = INF
    safety_velocity_limit: float = INF
    height: float = 0.9
    swingup_deadtime: float = 1.0
    targets_per_disturbance: int = 10

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("name", "plant"):
                if not isinstance(value, str):
                    raise TypeError(f"Protocol.{f.name} must be a str, got {value!r}")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
                raise ValueError(f"Protocol.{f.name} must be a number, got {value!r}")
            if value < 0 or (value == 0 and f.name in ("dt", "t_final", "reset_length", "pid_dt")):
                raise ValueError(f"Protocol.{f.name} must be > 0, got {value!r}")
        if self.plant not in PlantParams.presets():
            raise ValueError(f"Protocol.plant {self.plant!r} is no plant preset; allowed: {PlantParams.presets()}")

    @property
    def has_state_limits(self) -> bool:
        """Whether a limit violation can force a reset (then reset windows depend on the trajectory)."""
        return math.isfinite(self.position_limit) or math.isfinite(self.velocity_limit)

    @property
    def has_safety_limits(self) -> bool:
        """Whether a safety violation can end a trial early."""
        return math.isfinite(self.safety_position_limit) or math.isfinite(self.safety_velocity_limit)

    @property
    def n_targets(self) -> int:
        """Number of reset targets GPTC-V2 draws (``10·n + 1``); limit-forced resets use the spare ones."""
        return self.targets_per_disturbance * self.n_disturbances + 1

    def reset_gains(self) -> PIDGains:
        """The reset PID's gains and limits (GPTC-V2's ``kp``, ``ki``, ``kd``, its dt and clips)."""
        return PIDGains(self.kp, self.ki, self.kd, self.pid_dt, self.pid_position_limit, self.pid_torque_limit)

    def reset_push(self) -> ResetPush:
        """The reset controller as it pushes: its PID, called every ``dt``, for ``reset_length`` (for training
        resets that imitate it, :class:`~areapo_torchrl.transforms.DisturbanceReset`)."""
        return ResetPush(self.reset_gains(), self.dt, self.reset_length)

    def plant_params(self) -> PlantParams:
        """The plant of this protocol (B = I, ±``pid_torque_limit`` clip on both joints in the simulator)."""
        return PlantParams.from_preset(self.plant)


PROTOCOLS: dict[str, Protocol] = {
    "sim_2025": Protocol(name="sim_2025"),
    "hardware_2025": Protocol(
        name="hardware_2025",
        plant="design_C.1/model_1.0",
        n_disturbances=10,
        reset_length=1.0,
        kp=2.0,
        ki=0.0,
        kd=0.3,
        pid_position_limit=3.0,
        position_limit=3.5 * math.pi,
        velocity_limit=20.0,
        safety_position_limit=4.0 * math.pi,
        safety_velocity_limit=25.0,
    ),
}


def get_protocol(protocol: str | Protocol) -> Protocol:
    """A preset by name (``"sim_2025"``, ``"hardware_2025"``), or a :class:`Protocol` passed through."""
    if isinstance(protocol, Protocol):
        return protocol
    if not isinstance(protocol, str) or protocol not in PROTOCOLS:
        raise ValueError(f"unknown evaluation protocol {protocol!r}; allowed: {sorted(PROTOCOLS)}")
    return PROTOCOLS[protocol]
