"""Hand-E Modbus RTU: minimalmodbus host vs the independent emulator over a real pty."""

from __future__ import annotations

import time

import numpy as np
import pytest

from ura.systems.hardware.hande_emulator import STROKE, HandEEmulator, crc16
from ura.systems.hardware.hande_modbus import (
    HandECommand,
    HandEFault,
    HandEModbus,
    HandEStatus,
    gap_to_byte,
    release_on_sensor_fault,
)
from ura.systems.tactile import TaxelReadout

pytest.importorskip("minimalmodbus")

# Robotiq's manual examples (2F / Hand-E "Modbus RTU example"): byte-exact.
CLEAR_ACT = bytes.fromhex("091003E8000306000000000000" "7330")
SET_ACT = bytes.fromhex("091003E8000306010000000000" "72E1")
READ_STATUS = bytes.fromhex("090407D00003" "B1CE")
CLOSE_FULL = bytes.fromhex("091003E8000306090000FFFFFF" "4229")


@pytest.fixture()
def emu():
    e = HandEEmulator(object_width=None, activation_time=0.1).start()
    yield e
    e.stop()


def test_crc_and_activation_sequence_bytes(emu) -> None:
    assert crc16(b"\x09\x04\x07\xd0\x00\x03") == 0xCEB1
    with HandEModbus(emu.port) as g:
        st = g.activate(timeout=2.0)
        assert st.activated and st.gACT == 1 and st.gFLT == 0
        assert emu.requests[0] == CLEAR_ACT
        assert emu.requests[1] == SET_ACT
        assert emu.requests[2] == READ_STATUS
        # FC16 echo reply: id, fc, address, quantity, CRC
        assert emu.responses[0][:6] == bytes.fromhex("091003E80003")
        g.write(HandECommand.move(0.0, 0.150, 185.0))
        assert emu.requests[-1] == CLOSE_FULL


def test_move_to_position_and_object_detection() -> None:
    with HandEEmulator(object_width=0.020, activation_time=0.05) as e, HandEModbus(e.port) as g:
        g.activate()
        st = g.move(0.030, speed=0.15, force=50.0)
        assert st.gOBJ == 3 and st.gap == pytest.approx(0.030, abs=2.5e-4)
        assert st.gPR == gap_to_byte(0.030)
        st = g.move(0.0, speed=0.15, force=100.0)  # closes on the 20 mm object
        assert st.gOBJ == 2 and st.object_detected
        assert st.gap == pytest.approx(0.020, abs=2.5e-4)
        assert st.current > 0


def test_gripper_fault_releases_to_the_safe_open_state() -> None:
    with HandEEmulator(object_width=0.020, activation_time=0.05) as e, HandEModbus(e.port) as g:
        g.activate()
        g.move(0.0, speed=0.15)
        e.inject_fault(0x0E)  # overcurrent
        with pytest.raises(HandEFault, match="0x0E.*overcurrent.*released"):
            g.check(g.status())
        assert e.out_regs[0] & 0x10  # rATR set by the host
        st = g.wait_released(timeout=3.0)
        assert st.gFLT == 0x0F and st.gap == pytest.approx(STROKE, abs=2.5e-4)
        # a reset clears it and the gripper can be activated again
        st = g.activate()
        assert st.gFLT == 0 and st.activated


def test_sensor_fault_releases_the_gripper() -> None:
    ro = TaxelReadout()
    with HandEEmulator(object_width=0.010, activation_time=0.05) as e, HandEModbus(e.port) as g:
        g.activate()
        g.move(0.0, speed=0.15)
        bad = np.full((1, 25), 100.0)
        bad[0, 7] = np.nan
        with pytest.raises(HandEFault, match="tactile sensor fault.*taxel 7"):
            release_on_sensor_fault(g, ro.validate, bad)
        assert g.wait_released(timeout=3.0).gap == pytest.approx(STROKE, abs=2.5e-4)
        with pytest.raises(HandEFault, match="channels"):
            release_on_sensor_fault(g, ro.validate, np.zeros((1, 12)))


def test_no_answer_wrong_address_and_bad_crc(emu) -> None:
    with HandEModbus(emu.port, slave_id=3, timeout=0.05) as g, pytest.raises(
            HandEFault, match="status read failed"):
        g.status()
    assert emu.handle(READ_STATUS[:-1] + b"\x00") is None  # corrupted CRC: silent
    exc = emu.handle(bytes.fromhex("090407D50003") + crc16(
        bytes.fromhex("090407D50003")).to_bytes(2, "little"))
    assert exc is not None and exc[1] == 0x84 and exc[2] == 0x02  # illegal data address
    with pytest.raises(ValueError, match="outside the stroke"):
        HandECommand.move(0.06)


def test_status_vector_round_trip() -> None:
    st = HandEStatus.from_registers([(3 << 4 | 2 << 6 | 0x09) << 8, 0x0E00 | 0x80, 0x4021])
    assert (st.gACT, st.gGTO, st.gSTA, st.gOBJ, st.gFLT, st.gPR, st.gPO, st.gCU) == (
        1, 1, 3, 2, 0x0E, 0x80, 0x40, 0x21)
    assert HandEStatus.from_vector(st.vector()) == st
    assert st.major_fault and "overcurrent" in st.fault_text
    time.sleep(0)
