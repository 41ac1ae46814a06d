"""Pick-and-place sequencer of the warehouse cell (thesis Sec. 1.5.4, Fig. 1.38).

One operation per cable: approach A (above, then down), grip, up, approach B (above, then
just above), slowly down to B (the insertion into the clips when filling, checked on the
insertion force), release, up. Filling: A is the Komax release point, B the cable's
warehouse slot; unloading: A the slot, B the delivery point of the wiring cell. Motions are
rest-to-rest quintic
(``poly5``, Eq. 4.28-4.32 of the thesis's trajectory chapter) joint segments between
configurations solved beforehand (:mod:`.warehouse_ik`); the station's joint driver tracks
the ``position_command``.

Insertion check: while the cable goes down into the clips the ``insertion_force`` input (the
wrist F/T) is compared with the clip's limit (the force at which its tabs reach the yield
strain, :func:`ura.systems.cells.clips.force_limit`). The insertion starts once the arm has
settled just above the clips (every joint within ``reach_tol``). After the snap (a peak of at
least half the clip's nominal force ``snap_force``, then the force falling below
``snap_fraction`` of it) a force rising again is the limit tab under the cable:
seated. Before the snap, above the limit -> the insertion is
flagged failed, the arm backs out to just above B and retries, up to ``max_attempts``; a descent
that ends without the snap (the force falling below ``snap_fraction`` of its peak) is a
failure too. Retention check (operations with ``b_check``): once seated, the still-gripped
cable is lifted to ``b_check`` above the snap line; intact tabs resist (the wrist reads a
pull, a negative insertion force), yielded ones do not: a settled pull below ``hold_threshold``
is a
failed attempt too (flagged, backed out with the cable, retried); a pull that reaches it:
the fingertips open. After the last failed attempt the cable is released above the slot
(rejected) and the slot stays empty.

Ports: inputs ``position_measured`` (n,), ``gripper_status`` (4,) (the 2FG7's),
``insertion_force`` (1,); outputs ``position_command`` (n,) [rad], ``gripper_command`` (2,)
(jaw width [m], force [N]), ``progress`` (10,) = (operation, phase, attempt, operations done,
operations failed (cable rejected or nothing to grip), retries, insertion attempts flagged
failed, finished, peak force of the current insertion [N], retention checks failed).
State: one abstract :class:`SequencerState`, updated every ``period``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, LeafSystem, State

from .gripper_2fg7 import Gripper2FG7Params

# phases: (name, target waypoint of Operation, kind)
PHASES = (
    ("a_above", "a_above", "move"), ("a_down", "a", "short"), ("grip", "a", "grip"),
    ("a_up", "a_above", "short"), ("b_above", "b_above", "move"), ("b_pre", "b_pre", "short"),
    ("b_down", "b", "insert"), ("release", "b", "release"), ("b_up", "b_above", "short"),
    ("back_out", "b_pre", "short"), ("reject", "b_pre", "release"),
    ("pull_check", "b_check", "check"),
)
PHASE = {name: k for k, (name, _, _) in enumerate(PHASES)}


@dataclass(frozen=True)
class Operation:
    """One cable moved from A to B: joint configurations [rad], (n,) each."""

    cable: int
    a_above: np.ndarray
    a: np.ndarray
    b_above: np.ndarray
    b_pre: np.ndarray  # just above B: the slow final stroke (the insertion) starts here
    b: np.ndarray
    insert: bool  # monitor the insertion force on the way down to b
    # the retention check after the snap: lift the still-gripped cable to b_check (above the
    # snap line) and require a pull of at least hold_threshold [N]; None: no check
    b_check: np.ndarray | None = None
    hold_threshold: float = 0.0


@dataclass(frozen=True)
class SequencerTiming:
    move: float = 1.2  # [s] between stations
    short: float = 0.4  # [s] the approach / retreat strokes
    insert: float = 0.8  # [s] the final (insertion) stroke
    grip_timeout: float = 0.6  # [s]
    release: float = 0.2  # [s] minimum dwell after the fingertips open
    settle: float = 0.3  # [s] after the insertion stroke, the longest wait for the snap
    reach_timeout: float = 1.0  # [s] the longest wait for the arm to settle above the clips
    reach_tol: float = 2e-3  # [rad] settled: every joint within this of its target
    check: float = 0.3  # [s] the retention check's lift


@dataclass(frozen=True)
class SequencerState:
    op: int = 0
    phase: int = 0
    t0: float = 0.0
    q_from: tuple[float, ...] = ()
    attempt: int = 0
    peak: float = 0.0
    snapped: bool = False
    done: int = 0
    failed: int = 0
    retried: int = 0
    flagged: int = 0  # insertion attempts flagged failed (over the limit / no snap / no hold)
    pull: float = 0.0  # the pull read in the current retention check [N]
    unretained: int = 0  # retention checks failed (a seated cable that did not hold)
    finished: bool = False
    results: tuple[int, ...] = ()  # per operation: 0 pending, 1 done, 2 failed

    def __deepcopy__(self, memo: dict) -> SequencerState:
        # immutable (frozen, tuples of numbers and strings): Drake's state copies share it
        return self


def poly5(tau: float) -> float:
    """Rest-to-rest quintic time law s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, tau in [0, 1]."""
    t = min(max(tau, 0.0), 1.0)
    return t ** 3 * (10.0 - 15.0 * t + 6.0 * t ** 2)


class WarehouseSequencer(LeafSystem):
    """Cable-by-cable pick, place / insert, release (module docstring)."""

    def __init__(self, operations: list[Operation], q0: np.ndarray, force_limit: float,
                 snap_force: float, *,
                 timing: SequencerTiming | None = None, gripper: Gripper2FG7Params | None = None,
                 grip_force: float = 40.0, max_attempts: int = 3, snap_fraction: float = 0.3,
                 period: float = 0.005) -> None:
        super().__init__()
        if max_attempts < 1:
            raise ValueError(f"max_attempts must be >= 1, got {max_attempts}")
        self.ops = operations
        self.timing = timing or SequencerTiming()
        self.gripper = gripper or Gripper2FG7Params()
        self.force_limit, self.grip_force = float(force_limit), float(grip_force)
        self.snap_force = float(snap_force)
        self.max_attempts, self.snap_fraction = max_attempts, snap_fraction
        self.q0 = np.asarray(q0, dtype=float)
        n = self.q0.size
        st0 = SequencerState(q_from=tuple(self.q0), results=(0,) * len(operations),
                             finished=not operations)
        self._state = self.DeclareAbstractState(AbstractValue.Make(st0))
        self._q = self.DeclareVectorInputPort("position_measured", n)
        self._grip = self.DeclareVectorInputPort("gripper_status", 4)
        self._force = self.DeclareVectorInputPort("insertion_force", 1)
        deps = {self.abstract_state_ticket(self._state), self.time_ticket()}
        self.DeclareVectorOutputPort("position_command", n, self._command, deps)
        self.DeclareVectorOutputPort("gripper_command", 2, self._gripper_command, deps)
        self.DeclareVectorOutputPort("progress", 10, self._progress, deps)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

    # ------------------------------------------------------------------ helpers
    def _st(self, context: Context) -> SequencerState:
        return context.get_abstract_state(int(self._state)).get_value()

    def _duration(self, phase: int) -> float:
        kind = PHASES[phase][2]
        t = self.timing
        return {"move": t.move, "short": t.short, "insert": t.insert,
                "check": t.check}.get(kind, 0.0)

    def _target(self, st: SequencerState) -> np.ndarray:
        if st.finished:
            return np.asarray(st.q_from)
        return getattr(self.ops[st.op], PHASES[st.phase][1])

    def reference(self, st: SequencerState, t: float) -> np.ndarray:
        """(n,) joint reference [rad] at time t."""
        q_from = np.asarray(st.q_from)
        dur = self._duration(st.phase) if not st.finished else 0.0
        if dur <= 0:  # a wait (grip, release): hold where the phase started
            return q_from
        return q_from + (self._target(st) - q_from) * poly5((t - st.t0) / dur)

    def _command(self, context: Context, out: BasicVector) -> None:
        out.SetFromVector(self.reference(self._st(context), context.get_time()))

    def _gripper_command(self, context: Context, out: BasicVector) -> None:
        st = self._st(context)
        name = PHASES[st.phase][0]
        holding = not st.finished and name in ("grip", "a_up", "b_above", "b_pre", "b_down",
                                                "back_out", "pull_check")
        jaw = self.gripper.close_fingertips if holding else self.gripper.open_fingertips
        out.SetFromVector([jaw, self.grip_force])

    def _progress(self, context: Context, out: BasicVector) -> None:
        st = self._st(context)
        out.SetFromVector([st.op, st.phase, st.attempt, st.done, st.failed, st.retried,
                           st.flagged, float(st.finished), st.peak, st.unretained])

    def _go(self, st: SequencerState, phase: str, t: float, **changes) -> SequencerState:
        """Start ``phase`` at t from where the current reference is."""
        q = tuple(self.reference(st, t))
        return replace(st, phase=PHASE[phase], t0=t, q_from=q, **changes)

    def _next_op(self, st: SequencerState, t: float, result: int) -> SequencerState:
        results = list(st.results)
        results[st.op] = result
        q = tuple(self.reference(st, t))
        common = dict(results=tuple(results), attempt=0, peak=0.0, snapped=False, t0=t,
                      q_from=q, phase=0,
                      done=st.done + (result == 1), failed=st.failed + (result == 2))
        if st.op + 1 >= len(self.ops):
            return replace(st, finished=True, **common)
        return replace(st, op=st.op + 1, **common)

    def _seated(self, st: SequencerState, op: Operation, t: float) -> SequencerState:
        """After the snap: the retention check if the operation has one, else release."""
        if op.b_check is None:
            return self._go(st, "release", t)
        return self._go(st, "pull_check", t, pull=0.0)

    def _check(self, st: SequencerState, op: Operation, context: Context, t: float,
               elapsed: float) -> SequencerState:
        """The retention check: once the lift is done and the arm has settled at b_check
        (every joint within ``reach_tol``, or ``reach_timeout`` passed), the pull (minus the
        insertion force) must reach the operation's hold threshold (then release); otherwise
        the cable did not hold: flagged, backed out with the cable still gripped, retried.
        The settled reading, not the peak: the arm's overshoot past b_check would raise one
        intact clip's resistance toward two clips' (the resistance grows with the lift)."""
        pull = -float(self._force.Eval(context)[0])
        late = elapsed - self.timing.check
        error = np.abs(np.asarray(self._q.Eval(context)) - op.b_check).max()
        if late < 0 or (error > self.timing.reach_tol and late < self.timing.reach_timeout):
            return replace(st, pull=pull)
        if pull >= op.hold_threshold:
            return self._go(st, "release", t, pull=pull)
        return self._go(st, "back_out", t, pull=pull, flagged=st.flagged + 1,
                        unretained=st.unretained + 1)

    # ------------------------------------------------------------------ update
    def _update(self, context: Context, state: State) -> None:
        st = self._st(context)
        if not st.finished:
            st = self._step(st, context)
        state.get_mutable_abstract_state(int(self._state)).set_value(st)

    def _step(self, st: SequencerState, context: Context) -> SequencerState:  # noqa: C901
        t = context.get_time()
        name, _, kind = PHASES[st.phase]
        elapsed = t - st.t0
        gripped = bool(self._grip.Eval(context)[3] > 0.5)
        op = self.ops[st.op]
        if kind == "grip":
            if gripped:
                return self._go(st, "a_up", t)
            if elapsed > self.timing.grip_timeout:  # nothing to grip: next cable
                return self._next_op(st, t, 2)
            return st
        if kind == "release":
            if gripped or elapsed < self.timing.release:
                return st
            if name == "reject":
                return self._next_op(st, t, 2)
            return self._go(st, "b_up", t)
        if name == "pull_check":
            return self._check(st, op, context, t, elapsed)
        if name == "b_down" and op.insert:
            force = float(self._force.Eval(context)[0])
            peak = max(st.peak, force)
            # a snap: a peak of at least half the clip's nominal insertion force, then a drop
            # (a lower peak and a drop is the arm bouncing off the guides, not a snap)
            snapped = st.snapped or (peak > 0.5 * self.snap_force
                                     and force < self.snap_fraction * peak)
            if st.snapped and force > self.snap_fraction * st.peak:
                return self._seated(st, op, t)  # past the snap, on the limit tab: seated
            st = replace(st, peak=peak, snapped=snapped)
            if not snapped and force > self.force_limit:
                return self._go(st, "back_out", t, flagged=st.flagged + 1)
        if elapsed < self._duration(st.phase):
            return st
        if name == "b_pre" and elapsed < self._duration(st.phase) + self.timing.reach_timeout:
            error = np.abs(np.asarray(self._q.Eval(context)) - op.b_pre).max()
            if error > self.timing.reach_tol:
                return st  # let the arm settle above the clips before the insertion
        if name == "b_down":
            if op.insert and not st.snapped:
                late = elapsed - self._duration(st.phase)
                error = np.abs(np.asarray(self._q.Eval(context)) - op.b).max()
                if late < self.timing.settle or (error > self.timing.reach_tol
                                                 and late < self.timing.reach_timeout):
                    return st  # the arm lags its reference: wait for it and the snap
                return self._go(st, "back_out", t, flagged=st.flagged + 1)
            return self._seated(st, op, t) if op.insert else self._go(st, "release", t)
        if name == "back_out":
            if st.attempt + 1 < self.max_attempts:
                return self._go(st, "b_down", t, attempt=st.attempt + 1, peak=0.0,
                                snapped=False, retried=st.retried + 1)
            return self._go(st, "reject", t)
        if name == "b_up":
            return self._next_op(st, t, 1)
        order = ("a_above", "a_down", "grip", "a_up", "b_above", "b_pre", "b_down")
        return self._go(st, order[order.index(name) + 1], t)


__all__ = ["PHASES", "Operation", "SequencerState", "SequencerTiming", "WarehouseSequencer",
           "poly5"]
