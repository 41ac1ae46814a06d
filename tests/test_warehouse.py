"""The warehouse's LIFO filling plan (thesis Sec. 1.5.3-1.5.4): pairs per 4-clip block, both
ends 55 mm apart, unloading in wiring order. Properties over seeded random orders and sizes."""

from __future__ import annotations

import numpy as np
import pytest

from ura.systems.cells.warehouse import (
    CLIP_PITCH_M,
    WarehouseError,
    WarehouseLayout,
    can_serve,
    plan_fill,
    plan_for_wiring,
    unload_sequence,
)


def _simulate_fill(plan):
    """Place the cables one by one into a physical model of the matrix; every placement must
    go to an empty slot whose level below is already occupied (a cable lies on the one
    below), and a block is completed before the next is started."""
    occupied: dict[tuple[int, int, int], int] = {}
    open_blocks = []
    for slot in plan.slots:
        key = (slot.row, slot.column, slot.level)
        assert key not in occupied
        if slot.level == 1:
            assert (slot.row, slot.column, 0) in occupied
        if slot.block not in open_blocks:
            # the previous block is full before this one starts
            if open_blocks:
                last = open_blocks[-1]
                assert (last[0], last[1], 1) in occupied
            open_blocks.append(slot.block)
        occupied[key] = slot.cable
    return occupied


def _random_feasible_wiring(plan, rng):
    """A random order in which each block's top cable comes before its bottom cable: pop
    random free cables until none is left."""
    tops = {s.block: s for s in plan.slots if s.level == 1}
    free = [s for s in plan.slots if s.level == 1 or s.block not in tops]
    below = {s.block: s for s in plan.slots if s.level == 0 and s.block in tops}
    order = []
    while free:
        s = free.pop(int(rng.integers(len(free))))
        order.append(s.cable)
        if s.level == 1:
            free.append(below[s.block])
    return order


@pytest.mark.parametrize("seed", range(40))
def test_random_orders_and_sizes_unload_in_wiring_order(seed):
    rng = np.random.default_rng(seed)
    layout = WarehouseLayout(rows=int(rng.integers(1, 5)), columns=int(rng.integers(1, 6)))
    n = int(rng.integers(1, layout.capacity + 1))
    production = [int(i) for i in rng.permutation(1000)[:n]]  # arbitrary ids, CSV order
    plan = plan_fill(production, layout)
    assert [s.cable for s in plan.slots] == production  # fill = production order
    _simulate_fill(plan)
    # default (LIFO) wiring order and a random order the warehouse can serve
    for wiring in (None, _random_feasible_wiring(plan, rng)):
        seq = unload_sequence(plan, wiring)
        expected = plan.lifo_wiring_order() if wiring is None else wiring
        assert [s.cable for s in seq] == expected
    assert plan.lifo_wiring_order() == production[::-1]


def test_pairs_per_block_and_clip_pitch():
    layout = WarehouseLayout(rows=2, columns=3)
    plan = plan_fill(range(7), layout)
    blocks = [(s.block, s.level) for s in plan.slots]
    assert blocks == [((0, 0), 0), ((0, 0), 1), ((0, 1), 0), ((0, 1), 1), ((0, 2), 0),
                      ((0, 2), 1), ((1, 0), 0)]
    for s in plan.slots:
        ends = s.clips(layout)
        # both ends of a cable in two clips at the gripper's fixed pitch (55 mm)
        assert np.linalg.norm(ends[1] - ends[0]) == pytest.approx(CLIP_PITCH_M, abs=1e-12)
    top, bottom = plan.slots[1].centre(layout), plan.slots[0].centre(layout)
    assert top[2] - bottom[2] == pytest.approx(layout.level_pitch, abs=1e-12)


def test_orders_lifo_cannot_serve_are_refused():
    plan = plan_fill([10, 11, 12, 13])
    assert not can_serve(plan, [10, 11, 12, 13])  # bottom 10 before the 11 on top of it
    with pytest.raises(WarehouseError, match=r"cable 10 .*row 0, column 0.* cable 11"):
        unload_sequence(plan, [10, 11, 12, 13])
    assert can_serve(plan, [11, 13, 10, 12])  # interleaved blocks, tops first
    with pytest.raises(WarehouseError, match="every planned cable"):
        unload_sequence(plan, [11, 10, 13])


def test_capacity_and_bad_input():
    layout = WarehouseLayout(rows=2, columns=2)
    plan_fill(range(8), layout)
    with pytest.raises(WarehouseError, match=r"9 cables exceed the warehouse capacity of 8"):
        plan_fill(range(9), layout)
    with pytest.raises(WarehouseError, match="repeats"):
        plan_fill([1, 2, 1], layout)
    with pytest.raises(WarehouseError, match="block_pitch"):
        WarehouseLayout(block_pitch=0.05)


@pytest.mark.parametrize("seed", range(5))
def test_a_fill_planned_from_the_wiring_order_serves_it(seed):
    """Random wiring orders (not taken from any plan): a production-order fill of the CSV
    order never serves the CSV order once a block holds two cables; the fill planned from
    the wiring order (produced in its reverse) always serves it, and is physically valid."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 25))
    layout = WarehouseLayout(rows=3, columns=4)
    assert not can_serve(plan_fill(range(n), layout), list(range(n)))
    wiring = [int(c) for c in rng.permutation(n)]
    plan = plan_for_wiring(wiring, layout)
    _simulate_fill(plan)
    assert [s.cable for s in plan.slots] == wiring[::-1]
    assert [s.cable for s in unload_sequence(plan, wiring)] == wiring
