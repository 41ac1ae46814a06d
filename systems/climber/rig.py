"""An emulated CM3DP rig behind five emulated Marlin boards (for ``ura hw climber`` without
the robot, and the pty tests): the world the boards move.

* current proxy: the leg's :class:`~ura.systems.climber.insertion.InsertionModel` of the
  hole it is inserting into (structure + placement error), evaluated at the board's actual X
  position and the commanded candidate (y, z) (an emulated board executes exactly what it is
  sent, so the commanded and the realised offsets are the same);
* IMU: the accelerometer frame of a rigid frame whose corner heights start from a seeded tilt
  and move with the legs' vertical axes as the emulated boards report them (realised with
  ``actuator_gain``), as in :func:`~ura.systems.climber.simulation.simulate_climb`.

``actuator_gain=0`` gives a tilt that cannot be corrected; a ``placement`` outside the search
space a hole that cannot be found. Pure numpy + the emulators' observation API.
"""

from __future__ import annotations

import math

import numpy as np

from .insertion import CurrentModel, InsertionModel, leg_insertion_models
from .leveling import G, plane_accel
from .structure import Structure


class EmulatedRig:
    """Sensors of an emulated climber (see the module docstring).

    Args:
        structure: the generated structure.
        placement: (4, 2) [m] robot placement error per leg (search coordinates).
        emulators: board name -> object with ``position_mm() -> {"X":..,"Z":..}``
            (:class:`ura.systems.hardware.marlin_emulator.MarlinEmulator`).
        leg_xy: (4, 2) [m] lever arms of the legs (the sequencer's ``level_xy``).
        tilt0: (theta, psi) [rad] initial tilt.
        actuator_gain: realised / commanded corner motion.
        z_home: [m] leg Z at the frame's level.
        current: CurrentModel; seed: noise seed.
    """

    def __init__(self, structure: Structure, placement: np.ndarray, emulators: dict,
                 leg_xy: np.ndarray, tilt0: tuple[float, float] = (0.004, -0.003),
                 actuator_gain: float = 0.9, z_home: float = 0.0,
                 current: CurrentModel | None = None, seed: int = 0) -> None:
        self.structure = structure
        self.emulators = emulators
        self.xy = np.asarray(leg_xy, float)
        self.gain = float(actuator_gain)
        self.z_home = float(z_home)
        self.models: dict[int, list[InsertionModel]] = {
            leg: leg_insertion_models(structure, leg, np.asarray(placement)[leg - 1], current,
                                      seed) for leg in range(1, 5)}
        self.h0 = self.xy @ np.array([math.sin(tilt0[0]), math.sin(tilt0[1])])
        self.seed = int(seed)
        self._last: dict[int, tuple] = {}

    def current_mA(self, leg: int, x_m: float, candidate: tuple[float, float],
                   level: int) -> float:
        """[mA] current proxy of ``leg``'s horizontal actuator at actual X ``x_m``."""
        m = self.models[leg][min(level, len(self.models[leg]) - 1)]
        cm = m.model
        x_c, k = m.contact(*candidate)
        force = k * max(0.0, x_m - x_c) if math.isfinite(x_c) else 0.0
        inside = max(0.0, x_m - cm.standoff)
        return float(cm.free_current + cm.friction_slope * inside + force / cm.force_per_mA
                     + cm.noise * self._noise(leg, level, candidate, x_m))

    def _noise(self, leg: int, level: int, candidate: tuple[float, float], x_m: float) -> float:
        """Standard normal sample that depends only on the seed, the leg, the level, the
        candidate and X (to 0.01 mm): the same attempt gives the same current trace, however
        many samples the host takes or when (CPU load, link latency)."""
        key = (self.seed, 977, leg, level, *(int(round(v * 1e5)) for v in candidate),
               int(round(x_m * 1e5)))
        return float(np.random.default_rng([k & 0xFFFFFFFF for k in key]).normal())

    def heights(self) -> np.ndarray:
        """(4,) [m] frame heights at the legs from the emulated Z axes."""
        z = np.array([self.emulators[f"leg{i}"].position_mm()["Z"] / 1000.0
                      for i in range(1, 5)])
        dz = z - self.z_home
        dz = np.where(np.abs(dz) < 0.02, dz, 0.0)  # a lifted leg does not carry the frame
        return self.h0 - self.gain * dz

    def accel(self) -> np.ndarray:
        """(3,) [m/s^2] accelerometer frame (noise-free)."""
        return plane_accel(self.heights(), self.xy, G)
