"""Gymnasium environment: a Panda deposits a cable along a target path on a plate (Sec. 3.1.2).

The diagram: the arms station of scenario ``panda_ee_limits`` (its Panda, velocity control,
simulated plant at 1 ms), a task-priority controller with one end-effector task whose
reference comes from ports (:class:`~ura.systems.tp.EndEffectorTask` ``"port"``), and a
:class:`~ura.systems.dlo.system.CableSystem` whose first mass is attached to the Panda's end
effector frame's body through the station's ``body_poses`` / ``body_spatial_velocities``
ports, its reaction force fed back into the station's ``applied_spatial_force`` input: the arm
feels the cable (its weight shows in the joint torques; tests/test_dlo_env.py), on the plant
as on any body (tests/test_dlo_system.py).

* action (3,) in [-1, 1]: the end effector's linear velocity / ``max_speed`` [m/s]; the
  reference pose integrates it (kept in a box above the plate), orientation held;
* observation (3n + 14,) float32: cable points [m], Panda q [rad], qdot [rad/s];
* reward: minus the mean horizontal distance of the masses to the target segment minus their
  mean height above the plate [m];
* reset(seed): a cable drawn by :func:`ura.systems.dlo.randomization.sample_params` (E, A, k_d
  from :data:`ENV_RANGES`, n fixed: the observation's size), integrated as the stability rule
  says (semi-explicit Euler at 0.5 x bound, or implicit Euler at 1 ms where that step is below
  ``dt_min``), laid as an L from the end effector down to the plate and along it. The bound
  includes the plate (every mass resting on it: contact spring and damper, and the regularised
  friction's damping mu g / v_eps = 4905 1/s, which alone caps it at 0.41 ms): the rule's
  steps are ~0.17 ms, where a resting mass settles (above ~0.41 ms its tangential velocity
  flips sign every step, +-1 mm/s, without end).

Energy guard (issue 17: the rule's step bound is linearised on the laid cable, and a stiff cable
pushed into the plate is not covered by it). Env seed 4 (E = 162 MPa, r = 2.0 mm), 12 steps of
action -z: at the rule's 1.08e-4 s the cable's total energy went 0.12 -> 3.5 J, at dt / 4 it
stays ~0.12 J. Measured along the run (every 2 ms), the positive spectrum of M^-1 K stays
3.7-3.8e7 1/s^2 (lambda_max dt^2 = 0.43-0.45, the bound being 4), the segments strain by up
to +-9 % and the compression's geometric stiffness gives eigenvalues down to -1.5e6 1/s^2 (a
physical buckling mode, which no step bound removes); 0.75 x the rule's step blows up SOONER
(env step 4 instead of 10) and 0.5 x does not: the growth is not the linear step bound's (a
larger configuration-independent lambda bound, option (1) of the issue, would not have caught
it within 2x), so the env guards at run time instead (option (2)). Each explicit env step is
taken from a saved copy of the context; if the cable's total energy (mechanical +
dissipated, :class:`~ura.systems.dlo.system.CableSystem` ``energy``) rose by more than
:attr:`EnvConfig.energy_guard` x M g L beyond the work the gripper did on it (estimated as
``-(f_a0 + f_a1) / 2 . (a_1 - a_0)``, the attachment forces on the anchor at the step's ends
and the anchor's displacement), the step is discarded and redone with implicit Euler at 1 ms
(fixed step), which the episode keeps until the next reset (the stiff compressed state that
triggered it persists). The estimate's error on healthy runs is <= 0.041 M g L per step (seeds
0, 3, 4 at dt / 4), hence the default 0.1; seed 4's first bad step shows +0.94 M g L.
``info["integrator"]`` and ``info["guard_switched"]`` of :meth:`DloDepositionEnv.step` say
which integrator ran and whether this step switched. Seeds 0-11 of that push: unguarded,
seed 4 gains 18.3 M g L and seed 10 (E = 170 MPa) 0.78; guarded, both switch once and gain
<= 0.094 M g L; the other ten do not switch (gain <= 0.036). From the state before seed 4's
bad step, the cable alone (anchor fixed, or moving down at 0.2 m/s, continuously or as the
plant's 1 ms staircase) stays stable at the rule's step: the growth needs the two-way coupling
with the discrete (1 ms) arm, which a cable-only bound does not see. Cost: ~5 ms per explicit
env step (the context copy), 5.1-5.6 -> 4.2-4.8 random-policy steps/s on the shared 2-core box.
"""

from __future__ import annotations

import dataclasses as dc
from typing import Any

import gymnasium as gym
import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import BasicVector, Context, DiagramBuilder, LeafSystem

from ura.systems.dlo.model import CableParams
from ura.systems.dlo.randomization import choose_step, sample_params
from ura.systems.dlo.system import Attachment, CableSystem
from ura.systems.tp import EndEffectorGains, EndEffectorTask, SolverParams, TaskStack
from ura.systems.tp.controller import ControllerParams, TaskPriorityController, connect_to_station
from ura.systems.tp.kinematics import DrakeKinematics

from ..arms.station import make_station
from ..scenario import load_scenario

__all__ = ["ENV_RANGES", "DloDepositionEnv"]

ENV_RANGES: dict[str, tuple[float, float]] = {
    "youngs_modulus": (5e6, 200e6),  # [Pa] log-uniform: soft to medium cables
    "n": (10, 10),  # fixed: the observation's size
    "radius": (1e-3, 3e-3),  # [m]
    "damping": (1e-4, 1e-2),  # [N s/m] log-uniform
}


class _Reference(LeafSystem):
    """The EE task's reference ports from a vector parameter [p (3), q (4), V (6)]."""

    def __init__(self) -> None:
        super().__init__()
        self.DeclareNumericParameter(BasicVector(np.r_[np.zeros(3), 1.0, np.zeros(9)]))
        for name, sl in (("p_WE", slice(0, 3)), ("q_WE", slice(3, 7)), ("V_WE", slice(7, 13))):
            self.DeclareVectorOutputPort(
                name, sl.stop - sl.start,
                lambda c, o, sl=sl: o.SetFromVector(c.get_numeric_parameter(0).get_value()[sl]))


@dc.dataclass
class EnvConfig:
    """Settings (SI): cable length, plate height, env step, episode length, EE speed limit,
    target segment end points (x, y) on the plate, the reference's box."""

    length: float = 0.6
    plate_z: float = 0.0
    env_dt: float = 0.05
    max_steps: int = 60
    max_speed: float = 0.2
    target: tuple[tuple[float, float], tuple[float, float]] = ((0.55, -0.25), (0.55, 0.25))
    box_lo: tuple[float, float, float] = (0.25, -0.4, 0.08)
    box_hi: tuple[float, float, float] = (0.75, 0.45, 0.8)
    # explicit steps below this -> implicit Euler (cost); the plate's friction holds the rule's
    # explicit step to <= 0.5 x 0.41 ms, so this sits below that
    dt_min: float = 1e-4
    # energy guard (module docstring): the largest energy gain per env step beyond the
    # gripper's estimated work [M g L] before the step is redone with implicit Euler; None: off
    energy_guard: float | None = 0.1
    implicit_dt: float = 1e-3  # [s] the guard's implicit Euler step


class DloDepositionEnv(gym.Env):
    """Cable deposition (module docstring)."""

    metadata = {"render_modes": []}

    def __init__(self, config: EnvConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg = config or EnvConfig()
        self.base = CableParams(length=cfg.length, plate_z=cfg.plate_z)
        n = self.base.n
        scenario = load_scenario("panda_ee_limits")
        builder = DiagramBuilder()
        station = builder.AddNamedSystem("station", make_station(scenario))
        kin = DrakeKinematics.from_station(station, ["panda"])
        task = EndEffectorTask("ee", ["panda"], ["port"], EndEffectorGains(kp=5.0, kr=5.0))
        limits = kin.velocity_limits()
        ctrl = builder.AddNamedSystem("tp", TaskPriorityController(
            kin, TaskStack([[task]], SolverParams(velocity_limits=list(limits))),
            ControllerParams(period=1e-3, input_kind="state")))
        connect_to_station(builder, station, ctrl)
        ref = builder.AddNamedSystem("reference", _Reference())
        for name in ("p_WE", "q_WE", "V_WE"):
            builder.Connect(ref.GetOutputPort(name), ctrl.GetInputPort(f"ee.panda.{name}"))
        frame, _ = kin.resolve_frame("panda")
        self._X_BE = frame.GetFixedPoseInBodyFrame()
        self._ee_body = int(frame.body().index())
        cable = builder.AddNamedSystem("cable", CableSystem(self.base, None, [Attachment(
            0, self._ee_body, tuple(self._X_BE.translation()))]))
        for port in ("body_poses", "body_spatial_velocities"):
            builder.Connect(station.GetOutputPort(port), cable.GetInputPort(port))
        builder.Connect(cable.GetOutputPort("spatial_forces"),
                        station.GetInputPort("applied_spatial_force"))
        self.diagram = builder.Build()
        self._station, self._cable, self._ref = station, cable, ref
        self._sim = Simulator(self.diagram)
        self._default = self.diagram.CreateDefaultContext()
        self._saved = self.diagram.CreateDefaultContext()  # the energy guard's copy
        self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (3 * n + 14,), np.float32)
        self.choice = None
        self.params = self.base
        self._steps = 0
        self._integrator = "explicit"

    # ------------------------------------------------------------------ helpers
    def _ctx(self, system: LeafSystem) -> Context:
        return system.GetMyMutableContextFromRoot(self._sim.get_mutable_context())

    def _ee_pose(self) -> RigidTransform:
        poses = self._station.GetOutputPort("body_poses").Eval(
            self._station.GetMyContextFromRoot(self._sim.get_context()))
        return poses[self._ee_body] @ self._X_BE

    def _obs(self) -> np.ndarray:
        pts = self._cable.GetOutputPort("points").Eval(self._ctx(self._cable))
        x = self._station.GetOutputPort("panda.state_estimated").Eval(
            self._station.GetMyContextFromRoot(self._sim.get_context()))
        return np.concatenate([pts, x]).astype(np.float32)

    def _reward(self, obs: np.ndarray) -> float:
        pts = obs[: 3 * self.base.n].reshape(-1, 3).astype(float)
        a, b = (np.asarray(v, float) for v in self.cfg.target)
        d = b - a
        s = np.clip((pts[:, :2] - a) @ d / (d @ d), 0.0, 1.0)
        dist = np.linalg.norm(pts[:, :2] - (a + s[:, None] * d), axis=1)
        height = np.maximum(0.0, pts[:, 2] - (self.cfg.plate_z + self.params.radius))
        return -float(dist.mean() + height.mean())

    def _lay_cable(self, p_we: np.ndarray) -> np.ndarray:
        """(n, 3): from the EE straight down to the plate, then along +x on it."""
        p, n = self.params, self.params.n
        z0 = self.cfg.plate_z + p.radius
        drop = max(0.0, p_we[2] - z0)
        s = np.arange(n) * p.segment_length
        pts = np.tile(p_we, (n, 1))
        down = s <= drop
        pts[down, 2] = p_we[2] - s[down]
        pts[~down, 2] = z0
        pts[~down, 0] = p_we[0] + (s[~down] - drop)
        return pts

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.params = sample_params(self.np_random, self.base, ENV_RANGES)
        self.choice = choose_step(self.params, dt_min=self.cfg.dt_min)
        ctx = self._sim.get_mutable_context()
        ctx.SetTimeStateAndParametersFrom(self._default)
        self._cable.set_params(self._ctx(self._cable), self.params)
        X = self._ee_pose()
        ref = np.r_[X.translation(), X.rotation().ToQuaternion().wxyz(), np.zeros(6)]
        self._ctx(self._ref).get_mutable_numeric_parameter(0).SetFromVector(ref)
        self._cable.set_positions(self._ctx(self._cable), self._lay_cable(X.translation()))
        self._set_integrator(self.choice.integrator, self.choice.dt)
        self._steps = 0
        obs = self._obs()
        return obs, {"E_Pa": self.params.youngs_modulus, "radius_m": self.params.radius,
                     "k_d": self.params.damping, "integrator": self.choice.integrator,
                     "dt_s": self.choice.dt, "bound_s": self.choice.bound}

    def _set_integrator(self, integrator: str, dt: float) -> None:
        """Semi-explicit Euler ("explicit") or fixed-step implicit Euler at ``dt`` [s]."""
        scheme = "semi_explicit_euler" if integrator == "explicit" else "implicit_euler"
        integ = ResetIntegratorFromFlags(self._sim, scheme, dt)
        if scheme == "implicit_euler":
            integ.set_fixed_step_mode(True)
        self._integrator = integrator
        self._sim.Initialize()

    def _energy_and_anchor(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(cable total energy [J], anchor point (3,) [m], attachment force on it (3,) [N])."""
        ctx = self._cable.GetMyContextFromRoot(self._sim.get_context())
        e = float(self._cable.GetOutputPort("energy").Eval(ctx)[4])
        f = self._cable.GetOutputPort("spatial_forces").Eval(ctx)[0].F_Bq_W.translational()
        return e, self._cable.anchor_positions(ctx)[0].copy(), np.array(f)

    def _advance_guarded(self, t: float) -> bool:
        """Advance to ``t`` [s]; under semi-explicit Euler with the guard on, redo the step
        with implicit Euler if the energy grew (module docstring). True if it switched."""
        guard = self.cfg.energy_guard
        if self._integrator != "explicit" or guard is None:
            self._sim.AdvanceTo(t)
            return False
        saved = self._saved  # preallocated: copying into it costs ~5 ms, Clone() ~16 ms
        saved.SetTimeStateAndParametersFrom(self._sim.get_context())
        e0, a0, f0 = self._energy_and_anchor()
        self._sim.AdvanceTo(t)
        e1, a1, f1 = self._energy_and_anchor()
        work = -0.5 * float(np.dot(f0 + f1, a1 - a0))
        p = self.params
        gain = e1 - e0 - work
        if np.isfinite(gain) and gain <= guard * p.total_mass * p.gravity * p.length:
            return False
        self._sim.get_mutable_context().SetTimeStateAndParametersFrom(saved)
        self._set_integrator("implicit", self.cfg.implicit_dt)
        self._sim.AdvanceTo(t)
        return True

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        a = np.clip(np.asarray(action, float), -1.0, 1.0) * self.cfg.max_speed
        pctx = self._ctx(self._ref).get_mutable_numeric_parameter(0)
        ref = np.array(pctx.get_value())
        p = np.clip(ref[:3] + a * self.cfg.env_dt, self.cfg.box_lo, self.cfg.box_hi)
        v = (p - ref[:3]) / self.cfg.env_dt
        ref[:3], ref[7:10], ref[10:13] = p, 0.0, v
        pctx.SetFromVector(ref)
        t = self._sim.get_context().get_time() + self.cfg.env_dt
        switched = self._advance_guarded(t)
        self._steps += 1
        obs = self._obs()
        terminated = not bool(np.all(np.isfinite(obs)))
        if terminated:
            obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
        reward = -10.0 if terminated else self._reward(obs)
        truncated = self._steps >= self.cfg.max_steps
        return obs, reward, terminated, truncated, {"integrator": self._integrator,
                                                     "guard_switched": switched}
