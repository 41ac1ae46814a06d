"""The cable warehouse's filling plan: a LIFO matrix of 4-clip blocks (thesis Sec. 1.5.3-1.5.4).

The warehouse (Fig. 1.36) is a matrix of blocks, ``rows`` x ``columns``. A block holds two
cables one on top of the other (level 0 below, level 1 above); each cable is held by both of
its ends in two clips 55 mm apart (the gripper's fixed finger pitch, Sec. 1.5.2), so a block
is four clips. The robot fills the matrix in production order (the CSV order, which is the
Komax output order), in pairs: the bottom then the top level of a block before the next
block, blocks in row-major order from the matrix origin.

LIFO: in a block the top cable lies over the bottom one, so it must leave first; over the
whole matrix, unloading pops the fill stack (the last cable placed comes out first). The
default wiring order is therefore the reverse of the production order, and any wiring order
in which every block's top cable comes before its bottom cable can be served
(:func:`unload_sequence` finds the sequence and checks every removal is physically free;
an order that cannot be served raises naming the block).

Wiring order (an assumption, the thesis does not state the wiring cell's order): the
cables "are collected and organized in the same order in which they are produced, ensuring
traceability for subsequent wiring" (Sec. 1.5.1), the production order being the EPLAN CSV's
(the Komax works the list top to bottom); we take the CSV order to be the order the wiring
cell wants. A LIFO fill in production order can NOT serve it (a block's bottom cable comes
first in the CSV but lies under its top one): :func:`can_serve` says so
(``csv_order_servable``). :func:`plan_for_wiring` plans from a given wiring order instead:
the Komax produces the list in the reverse of the wiring order, the robot fills in that
order, and unloading (popping the stack) hands the cables out in the wiring order.

Capacity: 2 x rows x columns cables; more is an error naming the count (policy: no
overflow, the caller fills the warehouse in batches of at most ``capacity`` cables).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: Distance between the two clips that hold one cable's ends = the 2FG7 adapter's finger
#: pitch = the Komax release gripper's pitch [m] (Sec. 1.5.2).
CLIP_PITCH_M = 0.055


class WarehouseError(ValueError):
    """A plan that cannot be made (capacity) or an order it cannot serve."""


@dataclass(frozen=True)
class WarehouseLayout:
    """Geometry of the matrix, in the warehouse frame H (x along a row, y across rows, z up).

    The slot of block (row r, column c), level l has its centre (midway between its two
    clips) at ``(c * block_pitch, r * row_pitch + l * level_shift, l * level_pitch)`` [m];
    its clips are at x -/+ clip_pitch / 2. The top level stands behind the bottom one
    (``level_shift``, like stairs), so that the bottom clips can be reached from above; the
    top cable hangs over the bottom one, which is why it must leave first.
    """

    rows: int = 3
    columns: int = 4
    block_pitch: float = 0.09  # [m] along x (55 mm clip pitch + a clip's 25 mm + clearance)
    row_pitch: float = 0.07  # [m] along y
    level_pitch: float = 0.025  # [m] along z: the top cable above the bottom one
    level_shift: float = 0.03  # [m] along y: the top clips behind the bottom ones
    clip_pitch: float = CLIP_PITCH_M

    def __post_init__(self) -> None:
        if self.rows < 1 or self.columns < 1:
            raise WarehouseError(f"rows and columns must be >= 1, got {self.rows} x "
                                 f"{self.columns}")
        if not 0 < self.level_shift < self.row_pitch:
            raise WarehouseError(f"level_shift {self.level_shift} m must be in (0, row_pitch "
                                 f"{self.row_pitch} m): the top clips sit behind the bottom "
                                 "ones, within the block's row")
        if self.block_pitch <= self.clip_pitch:
            raise WarehouseError(f"block_pitch {self.block_pitch} m must exceed the clip pitch "
                                 f"{self.clip_pitch} m (the blocks would overlap)")

    @property
    def capacity(self) -> int:
        """Cables the matrix holds: two per block."""
        return 2 * self.rows * self.columns


@dataclass(frozen=True)
class Slot:
    """Where one cable goes: block (row, column), level (0 bottom, 1 top), the fill step."""

    cable: int  # the cable's production index
    step: int  # fill order, 0-based (= production order)
    row: int
    column: int
    level: int

    @property
    def block(self) -> tuple[int, int]:
        return (self.row, self.column)

    def centre(self, layout: WarehouseLayout) -> np.ndarray:
        """(3,) slot centre in the warehouse frame [m]."""
        return np.array([self.column * layout.block_pitch,
                         self.row * layout.row_pitch + self.level * layout.level_shift,
                         self.level * layout.level_pitch])

    def clips(self, layout: WarehouseLayout) -> np.ndarray:
        """(2, 3) the two clip positions (cable ends) in the warehouse frame [m]."""
        half = np.array([0.5 * layout.clip_pitch, 0.0, 0.0])
        c = self.centre(layout)
        return np.stack([c - half, c + half])


@dataclass(frozen=True)
class FillPlan:
    """The slots of a fill, in fill (= production) order."""

    layout: WarehouseLayout
    slots: tuple[Slot, ...]

    def slot_of(self, cable: int) -> Slot:
        for s in self.slots:
            if s.cable == cable:
                return s
        raise KeyError(f"cable {cable} is not in the plan")

    def lifo_wiring_order(self) -> list[int]:
        """The default wiring order: the fill stack popped (reverse production order)."""
        return [s.cable for s in reversed(self.slots)]


def plan_fill(production_order: Sequence[int], layout: WarehouseLayout | None = None,
              ) -> FillPlan:
    """Slots for the cables in ``production_order`` (their ids, in the order they come off
    the Komax): pairs per block (bottom, then top), blocks row-major.

    Raises WarehouseError when there are more cables than the capacity, or a repeated id.
    """
    layout = layout or WarehouseLayout()
    ids = list(production_order)
    if len(set(ids)) != len(ids):
        raise WarehouseError("production order repeats a cable id")
    if len(ids) > layout.capacity:
        raise WarehouseError(
            f"{len(ids)} cables exceed the warehouse capacity of {layout.capacity} "
            f"({layout.rows} rows x {layout.columns} blocks x 2 levels); fill in batches of "
            f"at most {layout.capacity}")
    slots = []
    for step, cable in enumerate(ids):
        block, level = divmod(step, 2)
        row, column = divmod(block, layout.columns)
        slots.append(Slot(cable, step, row, column, level))
    return FillPlan(layout, tuple(slots))


def plan_for_wiring(wiring_order: Sequence[int], layout: WarehouseLayout | None = None,
                    ) -> FillPlan:
    """The plan whose LIFO unload serves ``wiring_order``: the cables produced and placed in
    its reverse (``fill_order: reverse_of_wiring``); the plan's slots are in fill order."""
    return plan_fill(list(reversed(list(wiring_order))), layout)


def unload_sequence(plan: FillPlan, wiring_order: Sequence[int] | None = None) -> list[Slot]:
    """The slots to empty, in ``wiring_order`` (default: the LIFO order), each one free when
    it is taken (no cable on top of it in its block).

    Raises WarehouseError naming the block when a bottom cable would be needed before the
    cable on top of it, or when the order is not a permutation of the planned cables.
    """
    order = plan.lifo_wiring_order() if wiring_order is None else list(wiring_order)
    planned = sorted(s.cable for s in plan.slots)
    if sorted(order) != planned:
        raise WarehouseError("wiring order must list every planned cable exactly once")
    occupied = {(s.row, s.column, s.level): s for s in plan.slots}
    sequence = []
    for cable in order:
        slot = plan.slot_of(cable)
        above = occupied.get((slot.row, slot.column, slot.level + 1))
        if above is not None:
            raise WarehouseError(
                f"cable {cable} (block row {slot.row}, column {slot.column}, bottom) is "
                f"wired before cable {above.cable} on top of it: LIFO cannot serve this order")
        del occupied[(slot.row, slot.column, slot.level)]
        sequence.append(slot)
    return sequence


def can_serve(plan: FillPlan, wiring_order: Sequence[int]) -> bool:
    """Whether the warehouse can hand out ``wiring_order`` (each top cable before its
    bottom one)."""
    try:
        unload_sequence(plan, wiring_order)
    except WarehouseError:
        return False
    return True


__all__ = ["CLIP_PITCH_M", "FillPlan", "Slot", "WarehouseError", "WarehouseLayout",
           "can_serve", "plan_fill", "plan_for_wiring", "unload_sequence"]
