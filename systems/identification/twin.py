"""Digital twin of a velocity-controlled arm over LCM (thesis Sec. 3.2.3, Fig. 3.5).

* :class:`FrictionJointLcmEmulator`: the "real" robot, a :class:`~ura.systems.hardware.
  emulators.JointLcmEmulator` (``lcmt_ura_joint_command`` in, ``lcmt_ura_joint_status`` out,
  in process over the caller's DrakeLcm, e.g. ``memq://``) whose joints have HIDDEN per-joint
  damping and friction of a structure the twin does NOT have: Stribeck friction
  (:func:`~.twin_math.step_joints_stribeck`: static friction ``TwinArm.static_ratio`` x the
  kinetic mu to break away, decaying to mu over ``TwinArm.stribeck_velocity``), with 4x finer
  substeps than the twin, and Gaussian velocity-measurement noise.
* :class:`DigitalTwin`: a LeafSystem that simulates the viscous + Coulomb joint model of
  :mod:`.twin_math` (no Stribeck term) on the same velocity reference, matches its velocities
  with the measured ones streaming in (by status utime) and adapts the per-joint damping and
  friction online (:func:`~.twin_math.rpem_update`), with the joint curriculum gated by
  Eq. 3.19 (T = 200, rho = 0.90, Table 3.2).
* :func:`build_twin_diagram` / :func:`run_twin`: the diagram of Fig. 3.5: one reference
  generator (sines) feeds both the robot (through URA's joint LCM interface,
  :func:`~ura.systems.hardware.interfaces.add_joint_lcm_interface`, in velocity mode: open
  loop) and the twin; the robot's status feeds the twin.

Model mismatch: the twin's (zeta, mu) can match the robot only in effect: its Coulomb mu
stands for the Stribeck curve (between the kinetic mu and mu_s, nearer mu for motions that
spend little time near v = 0), so the estimates are compared with the hidden kinetic values
with that bias, and the velocity error stays above the noise near the velocity reversals.
``TwinArm(static_ratio=1)`` gives the robot the twin's own structure (Coulomb).

Timing: the interface publishes a command every ``dt``; the emulator steps its joints by the
command-utime step under the previous command and answers with a status stamped with the
command's utime. The twin, updated at the same period, steps its model under the previous
reference too, keeps the last :data:`HISTORY` (utime, v_sim, sensitivity) and pairs each new
status with the twin's state of the same utime, so the LCM round trip adds no bias.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Context, DiagramBuilder, DiscreteValues, LeafSystem

from ura.systems.hardware.emulators import JointLcmEmulator
from ura.systems.hardware.lcmtypes.lcmt_ura_joint_status import lcmt_ura_joint_status

from .twin_math import (
    RHO,
    T_SAMPLES,
    JointDrive,
    pearson_eq_3_19,
    rpem_update,
    step_joints,
    step_joints_stribeck,
)

#: twin states kept for pairing with late statuses
HISTORY = 32


@dataclass(frozen=True)
class TwinArm:
    """An arm for the twin experiment (arrays (n,), SI).

    Attributes:
        drive: the known inertia and actuator gain.
        damping, friction: the real robot's HIDDEN zeta [N m s/rad] and mu [N m].
        amplitude [rad/s], frequency [Hz]: the sinusoidal velocity reference per joint.
        static_ratio: the robot's static friction mu_s / mu (1: plain Coulomb, the twin's
            structure); stribeck_velocity [rad/s]: the Stribeck velocity v_s.
    """

    drive: JointDrive
    damping: np.ndarray
    friction: np.ndarray
    amplitude: np.ndarray
    frequency: np.ndarray
    static_ratio: float = 1.0
    stribeck_velocity: float = 0.05

    @property
    def num_joints(self) -> int:
        """n."""
        return self.drive.inertia.size

    def first(self, k: int) -> TwinArm:
        """The arm of the first ``k`` joints (shorter tests)."""
        return TwinArm(JointDrive(self.drive.inertia[:k], self.drive.gain[:k]),
                       self.damping[:k], self.friction[:k], self.amplitude[:k],
                       self.frequency[:k], self.static_ratio, self.stribeck_velocity)


def default_arm() -> TwinArm:
    """A 7-joint arm (TIAGo-like sizes): heavier, more damped proximal joints; the robot's
    friction is Stribeck with mu_s = 1.3 mu, v_s = 0.05 rad/s (the twin's model is Coulomb)."""
    return TwinArm(
        JointDrive([1.5, 1.5, 0.8, 0.8, 0.4, 0.25, 0.15], [50, 50, 30, 30, 15, 10, 6]),
        damping=np.array([40.0, 30.0, 15.0, 20.0, 8.0, 5.0, 3.0]),
        friction=np.array([18.0, 12.0, 6.0, 8.0, 3.0, 2.0, 1.2]),
        amplitude=np.array([0.5, 0.5, 0.6, 0.6, 0.8, 0.8, 1.0]),
        frequency=np.array([1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6]),
        static_ratio=1.3, stribeck_velocity=0.05,
    )


class FrictionJointLcmEmulator(JointLcmEmulator):
    """The emulated velocity-controlled robot with hidden damping and friction (module
    docstring). ``substep`` [s] is its integration step; ``velocity_noise`` [rad/s] the
    standard deviation added to the published velocities (seeded)."""

    def __init__(self, lcm, arm: TwinArm, *, command_channel: str = "TWIN_ARM_COMMAND",
                 status_channel: str = "TWIN_ARM_STATUS", substep: float = 2.5e-4,
                 velocity_noise: float = 1e-3, seed: int = 0) -> None:
        super().__init__(lcm, num_joints=arm.num_joints, command_channel=command_channel,
                         status_channel=status_channel, name="twin_arm", lower=-1e3,
                         upper=1e3, velocity_limit=10.0, accept_mode="velocity")
        self._drive = arm.drive
        self._zeta = np.asarray(arm.damping, dtype=float)
        self._mu = np.asarray(arm.friction, dtype=float)
        self._mu_s = float(arm.static_ratio) * self._mu
        self._v_s = np.full(arm.num_joints, float(arm.stribeck_velocity))
        self._substep = float(substep)
        self._noise = float(velocity_noise)
        self._rng = np.random.default_rng(seed)

    def step(self, dt: float) -> None:
        if not dt > 0:
            return
        u = self.v_cmd if self.control_mode == "velocity" else np.zeros(self.num_joints)
        substeps = max(1, int(np.ceil(dt / self._substep - 1e-9)))
        v_old = self.v
        self.v = step_joints_stribeck(self._drive, self.v, u, self._zeta, self._mu,
                                      self._mu_s, self._v_s, dt, substeps)
        self.q = self.q + 0.5 * (v_old + self.v) * dt
        self.time += dt

    def _make_status(self, utime: int) -> lcmt_ura_joint_status:
        msg = super()._make_status(utime)
        noise = self._noise * self._rng.standard_normal(self.num_joints)
        msg.velocity = (self.v + noise).tolist()
        msg.torque = (self._drive.gain * (self.v_cmd - self.v)).tolist()
        return msg


class _Layout:
    """Slices of the twin's discrete state vector (all floats)."""

    def __init__(self, n: int) -> None:
        sizes = {
            "v": n, "S": 2 * n, "theta": 2 * n, "P": 4 * n, "u_prev": n,
            "h_utime": HISTORY, "h_v": HISTORY * n, "h_S": HISTORY * 2 * n, "h_next": 1,
            "b_sim": T_SAMPLES * n, "b_real": T_SAMPLES * n, "b_next": 1, "b_count": 1,
            "since": 1, "active": 1, "last_utime": 1, "t_all": 1, "corr": n, "mae": n,
            "matched": 1, "corr0": n, "mae0": n,
        }
        self.slices, start = {}, 0
        for name, size in sizes.items():
            self.slices[name] = slice(start, start + size)
            start += size
        self.size = start

    def get(self, x: np.ndarray, name: str) -> np.ndarray:
        return x[self.slices[name]]


@dataclass(frozen=True)
class TwinSettings:
    """Estimator settings (see :func:`~.twin_math.rpem_update`).

    Attributes:
        dt: [s] update period (= the command/status period); substeps: twin model substeps.
        theta0: initial log10 (damping, friction), (2,) or (n, 2); default (0, 0): 1 and 1.
        p0: initial covariance [decades^2]; forgetting, noise_var, max_step, p_max as
            rpem_update (P's eigenvalues within [1e-7, p_max]).
        rho, window: the curriculum's Eq. 3.19 threshold and T (Table 3.2).
        pretrain: the first T paired samples only observe (the thesis's pre-training
            comparison, Fig. 3.6): their Eq. 3.19 and MAE are the nominal twin's.
    """

    dt: float = 0.01
    substeps: int = 10
    theta0: tuple = (0.0, 0.0)
    p0: float = 0.5
    forgetting: float = 0.995
    noise_var: float = 1e-3
    max_step: float = 0.1
    p_max: float = 1.0
    rho: float = RHO
    window: int = field(default=T_SAMPLES)
    pretrain: bool = True


class DigitalTwin(LeafSystem):
    """The online-adapted twin (module docstring).

    Input ports:
        velocity_reference: (n,) [rad/s], the reference the robot also gets.
        status: abstract ``lcmt_ura_joint_status`` (the robot's status subscriber's output).
    Output ports:
        velocity: (n,) [rad/s] the twin's joint velocities.
        damping: (n,) [N m s/rad]; friction: (n,) [N m], current estimates.
        correlation: (n,) Eq. 3.19 over the last T paired samples.
        velocity_mae: (n,) [rad/s] mean |v_real - v_sim| over the same window (-Eq. 3.20).
        curriculum: (2,) [active joints, time [s] all joints first reached rho (-1: not yet)].
    State: one discrete vector (:class:`_Layout`); nothing outside the Context.
    """

    def __init__(self, drive: JointDrive, settings: TwinSettings = TwinSettings()) -> None:
        super().__init__()
        if settings.window != T_SAMPLES:
            raise ValueError(f"the window is T = {T_SAMPLES} samples (Table 3.2)")
        self._drive, self._s = drive, settings
        n = self._n = drive.inertia.size
        self._L = _Layout(n)
        x0 = np.zeros(self._L.size)
        L = self._L
        x0[L.slices["theta"]] = np.broadcast_to(np.asarray(settings.theta0, float),
                                                (n, 2)).reshape(-1)
        x0[L.slices["P"]] = np.tile(settings.p0 * np.eye(2).reshape(-1), n)
        x0[L.slices["h_utime"]] = -1.0
        x0[L.slices["last_utime"]] = -1.0
        x0[L.slices["t_all"]] = -1.0
        x0[L.slices["active"]] = 1.0
        self._xi = self.DeclareDiscreteState(x0)
        self._u = self.DeclareVectorInputPort("velocity_reference", n)
        self._status = self.DeclareAbstractInputPort(
            "status", AbstractValue.Make(lcmt_ura_joint_status()))
        self.DeclarePeriodicDiscreteUpdateEvent(settings.dt, 0.0, self._update)
        outputs = {
            "velocity": (n, lambda x: L.get(x, "v")),
            "damping": (n, lambda x: 10.0 ** L.get(x, "theta").reshape(n, 2)[:, 0]),
            "friction": (n, lambda x: 10.0 ** L.get(x, "theta").reshape(n, 2)[:, 1]),
            "correlation": (n, lambda x: L.get(x, "corr")),
            "velocity_mae": (n, lambda x: L.get(x, "mae")),
            "curriculum": (2, lambda x: np.r_[L.get(x, "active"), L.get(x, "t_all")]),
        }
        for name, (size, fn) in outputs.items():
            self.DeclareVectorOutputPort(
                name, size,
                lambda context, out, fn=fn: out.SetFromVector(
                    fn(context.get_discrete_state(self._xi).get_value())),
                prerequisites_of_calc={self.xd_ticket()})

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        L, n, s = self._L, self._n, self._s
        x = context.get_discrete_state(self._xi).get_value().copy()
        theta = L.get(x, "theta").reshape(n, 2)
        # 1. the twin's model over the last period, under the previous reference
        v, S = step_joints(self._drive, L.get(x, "v"), L.get(x, "u_prev"),
                           10.0 ** theta[:, 0], 10.0 ** theta[:, 1], s.dt, s.substeps,
                           L.get(x, "S").reshape(n, 2))
        utime = round(context.get_time() * 1e6)
        k = int(x[L.slices["h_next"]][0])
        x[L.slices["h_utime"]][k] = utime
        L.get(x, "h_v").reshape(HISTORY, n)[k] = v
        L.get(x, "h_S").reshape(HISTORY, n, 2)[k] = S
        x[L.slices["h_next"]] = (k + 1) % HISTORY
        x[L.slices["v"]] = v
        x[L.slices["S"]] = S.reshape(-1)
        x[L.slices["u_prev"]] = self._u.Eval(context)
        # 2. a new status: pair it with the twin's state of the same utime, adapt
        msg = self._status.Eval(context)
        if msg.num_joints == n and msg.utime > x[L.slices["last_utime"]][0]:
            x[L.slices["last_utime"]] = msg.utime
            hit = np.flatnonzero(L.get(x, "h_utime") == msg.utime)
            if hit.size:
                self._adapt(x, hit[0], np.asarray(msg.velocity, float), context.get_time())
        discrete_state.get_mutable_vector(self._xi).SetFromVector(x)

    def _adapt(self, x: np.ndarray, k: int, v_real: np.ndarray, now: float) -> None:
        L, n, s = self._L, self._n, self._s
        v_sim = L.get(x, "h_v").reshape(HISTORY, n)[k]
        psi = L.get(x, "h_S").reshape(HISTORY, n, 2)[k]
        active = int(x[L.slices["active"]][0])
        mask = np.arange(n) < active
        if not s.pretrain or x[L.slices["matched"]][0] >= T_SAMPLES:
            theta, P = rpem_update(L.get(x, "theta").reshape(n, 2),
                                   L.get(x, "P").reshape(n, 2, 2), psi, v_real - v_sim, mask,
                                   forgetting=s.forgetting, noise_var=s.noise_var,
                                   max_step=s.max_step, p_max=s.p_max)
            x[L.slices["theta"]] = theta.reshape(-1)
            x[L.slices["P"]] = P.reshape(-1)
        b = int(x[L.slices["b_next"]][0])
        L.get(x, "b_sim").reshape(T_SAMPLES, n)[b] = v_sim
        L.get(x, "b_real").reshape(T_SAMPLES, n)[b] = v_real
        x[L.slices["b_next"]] = (b + 1) % T_SAMPLES
        x[L.slices["b_count"]] += 1
        x[L.slices["since"]] += 1
        x[L.slices["matched"]] += 1
        if x[L.slices["b_count"]][0] < T_SAMPLES:
            return
        sim = L.get(x, "b_sim").reshape(T_SAMPLES, n)
        real = L.get(x, "b_real").reshape(T_SAMPLES, n)
        corr = pearson_eq_3_19(sim, real)
        x[L.slices["corr"]] = corr
        x[L.slices["mae"]] = np.mean(np.abs(real - sim), axis=0)
        if x[L.slices["b_count"]][0] == T_SAMPLES:  # the first window (pre-training)
            x[L.slices["corr0"]] = corr
            x[L.slices["mae0"]] = x[L.slices["mae"]]
        # curriculum: a new joint once the active joints' median reaches rho over a window
        # filled since the last activation
        if (active < n and x[L.slices["since"]][0] >= T_SAMPLES
                and np.median(corr[:active]) >= s.rho):
            x[L.slices["active"]] = active + 1
            x[L.slices["since"]] = 0
        if (x[L.slices["t_all"]][0] < 0 and int(x[L.slices["active"]][0]) == n
                and np.all(corr >= s.rho) and x[L.slices["since"]][0] >= T_SAMPLES):
            x[L.slices["t_all"]] = now


@dataclass(frozen=True)
class TwinResult:
    """What :func:`run_twin` measured (SI; arrays (n,)).

    Attributes:
        seconds_to_rho: [s] simulated time until every joint was active with Eq. 3.19 >= rho
            (None: not within the run); wall_seconds: [s] host time of the run.
        velocity_mae: [rad/s] per joint over the last T paired samples (-Eq. 3.20).
        initial_correlation, initial_mae: Eq. 3.19 and the MAE of the first window (the
            nominal twin when ``TwinSettings.pretrain``).
        damping, friction: the twin's final estimates; hidden_damping, hidden_friction: truth.
        active_joints: joints in the curriculum at the end; matched: paired samples.
        log_t, log_corr, log_damping, log_friction: (K,), (K, n) sampled every 0.1 s.
        traces: {"t": (M,), "reference", "robot", "twin": (M, n)} velocities [rad/s] every
            update period (the robot's as measured, through LCM).
    """

    seconds_to_rho: float | None
    wall_seconds: float
    velocity_mae: np.ndarray
    initial_correlation: np.ndarray
    initial_mae: np.ndarray
    damping: np.ndarray
    friction: np.ndarray
    hidden_damping: np.ndarray
    hidden_friction: np.ndarray
    active_joints: int
    matched: int
    log_t: np.ndarray
    log_corr: np.ndarray
    log_damping: np.ndarray
    log_friction: np.ndarray
    traces: dict = field(default_factory=dict)


def build_twin_diagram(arm: TwinArm, settings: TwinSettings, lcm, *,
                       command_channel: str = "TWIN_ARM_COMMAND",
                       status_channel: str = "TWIN_ARM_STATUS", log_period: float = 0.1):
    """The diagram of Fig. 3.5 on ``lcm`` (module docstring).

    Returns:
        (diagram, twin, loggers {name: VectorLogSink}).
    """
    from pydrake.systems.lcm import LcmInterfaceSystem
    from pydrake.systems.primitives import Sine, VectorLogSink

    from ura.systems.hardware.interfaces import add_joint_lcm_interface

    n = arm.num_joints
    builder = DiagramBuilder()
    builder.AddNamedSystem("lcm_interface", LcmInterfaceSystem(lcm))
    ref = builder.AddNamedSystem("reference", Sine(np.asarray(arm.amplitude, float),
                                                   2 * np.pi * np.asarray(arm.frequency),
                                                   np.zeros(n)))
    ports = add_joint_lcm_interface(
        builder, lcm, name="arm", num_joints=n, control_mode="velocity",
        command_channel=command_channel, status_channel=status_channel,
        publish_period=settings.dt, status_timeout=10 * settings.dt)
    twin = builder.AddNamedSystem("twin", DigitalTwin(arm.drive, settings))
    builder.Connect(ref.get_output_port(0), ports.command)
    builder.Connect(ref.get_output_port(0), twin.GetInputPort("velocity_reference"))
    builder.Connect(ports.subscriber.get_output_port(), twin.GetInputPort("status"))
    loggers = {}
    for name in ("correlation", "damping", "friction"):
        sink = builder.AddNamedSystem(f"log_{name}", VectorLogSink(n, log_period))
        builder.Connect(twin.GetOutputPort(name), sink.get_input_port())
        loggers[name] = sink
    for name, port in (("reference", ref.get_output_port(0)),
                       ("robot", ports.velocity_estimated),
                       ("twin", twin.GetOutputPort("velocity"))):
        sink = builder.AddNamedSystem(f"trace_{name}", VectorLogSink(n, settings.dt))
        builder.Connect(port, sink.get_input_port())
        loggers[f"trace_{name}"] = sink
    return builder.Build(), twin, loggers


def run_twin(arm: TwinArm | None = None, settings: TwinSettings = TwinSettings(), *,
             duration: float = 40.0, url: str = "memq://", seed: int = 0,
             stop_at_rho: bool = False) -> TwinResult:
    """Runs robot + twin for ``duration`` [s] of simulated time; returns a :class:`TwinResult`.

    ``stop_at_rho``: end as soon as every joint reached rho (plus one window, for the MAE).
    """
    import time

    from pydrake.systems.analysis import Simulator

    from ura.systems.hardware.transport import open_lcm

    arm = default_arm() if arm is None else arm
    lcm = open_lcm(url)
    emulator = FrictionJointLcmEmulator(lcm, arm, seed=seed)
    diagram, twin, loggers = build_twin_diagram(arm, settings, lcm)
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    twin_ctx = twin.GetMyContextFromRoot(ctx)
    start = time.perf_counter()
    sim.Initialize()
    t, chunk = 0.0, 1.0
    while t < duration - 1e-9:
        t = min(duration, t + chunk)
        sim.AdvanceTo(t)
        t_all = twin.GetOutputPort("curriculum").Eval(twin_ctx)[1]
        if stop_at_rho and 0 <= t_all <= t - settings.window * settings.dt:
            break
    wall = time.perf_counter() - start
    if emulator.handler_errors:
        raise RuntimeError(f"emulated robot: {emulator.handler_errors[-1]}")
    cur = twin.GetOutputPort("curriculum").Eval(twin_ctx)
    logs = {k: v.FindLog(ctx) for k, v in loggers.items()}
    x = twin_ctx.get_discrete_state(0).get_value()
    return TwinResult(
        seconds_to_rho=float(cur[1]) if cur[1] >= 0 else None, wall_seconds=wall,
        velocity_mae=twin.GetOutputPort("velocity_mae").Eval(twin_ctx).copy(),
        initial_correlation=twin._L.get(x, "corr0").copy(),
        initial_mae=twin._L.get(x, "mae0").copy(),
        damping=twin.GetOutputPort("damping").Eval(twin_ctx).copy(),
        friction=twin.GetOutputPort("friction").Eval(twin_ctx).copy(),
        hidden_damping=np.asarray(arm.damping, float),
        hidden_friction=np.asarray(arm.friction, float),
        active_joints=int(cur[0]), matched=int(twin._L.get(x, "matched")[0]),
        log_t=logs["correlation"].sample_times(), log_corr=logs["correlation"].data().T,
        log_damping=logs["damping"].data().T, log_friction=logs["friction"].data().T,
        traces={"t": logs["trace_twin"].sample_times(),
                **{k: logs[f"trace_{k}"].data().T for k in ("reference", "robot", "twin")}},
    )
