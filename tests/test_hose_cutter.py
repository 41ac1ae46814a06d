"""Hose cutter (thesis Sec. 1.3.4, Eq. 1.10): protocol bytes on a real pty, the named faults,
and the one CutterSystem on the simulated model and on the emulated board."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import serial
from pydrake.systems.analysis import InitializeParams, Simulator
from pydrake.systems.framework import DiagramBuilder

from ura.systems.hardware.cutter_emulator import CutterEmulator
from ura.systems.hose.cutter import (
    CUTTER_ENDSTOP,
    CUTTER_OK,
    CUTTER_REJECTED,
    CUTTER_STALL,
    CUTTER_UNPLUGGED,
    CutterSystem,
    SerialCutterBackend,
    SimCutterBackend,
)
from ura.systems.hose.cutter_host import (
    CutterEndstopFault,
    CutterGarbledFault,
    CutterHost,
    CutterRejected,
    CutterStallFault,
    CutterTimeoutFault,
    CutterUnpluggedFault,
)
from ura.systems.hose.cutter_protocol import CutterParams, FrameError, decode, encode, steps_per_mm

FAST = 200.0  # [mm/s] emulator feeds for short tests (the real board: 2.5 / 2 mm/s)
POS_TOL = 1e-6  # [m] one microstep is 0.625 um


@pytest.fixture
def emu():
    e = CutterEmulator(feed_mm_s=FAST, homing_mm_s=FAST, start_mm=6.0).start()
    yield e
    e.stop()


@pytest.fixture
def host(emu):
    h = CutterHost(emu.port, timeout=0.2, retries=2)
    yield h
    h.close()


def test_steps_per_mm_eq_1_10():
    assert steps_per_mm(200, 8, 1.0) == pytest.approx(1600.0, rel=1e-12)  # exact small ints
    p = CutterParams()
    assert p.steps_per_mm == pytest.approx(1600.0, rel=1e-12)
    assert p.to_steps(0.0125) == 20000
    assert CutterParams(microsteps=16, screw_lead=0.002).steps_per_mm == pytest.approx(1600.0)
    with pytest.raises(ValueError):
        CutterParams(screw_lead=0.0)


def test_frames_encode_decode():
    assert encode(7, "STATUS") == b"7 STATUS*03\n"
    assert decode(b"7 ST 0 1 0 0 0*01\n") == (7, ["ST", "0", "1", "0", "0", "0"])
    with pytest.raises(FrameError, match="checksum mismatch"):
        decode(b"7 ST 0 1 0 0 1*01\n")
    with pytest.raises(FrameError, match="no '\\*CK'"):
        decode(b"7 ST 0 1\n")


def test_exact_bytes_home_move_cut(emu, host):
    with pytest.raises(CutterRejected) as exc:
        host.move_to(0.010)
    assert exc.value.code == "NOTHOMED"
    host.home()
    st = host.wait_idle(5.0)
    assert st.homed and st.steps == 0
    host.move_to(0.0125)
    st = host.wait_idle(5.0)
    assert st.steps == 20000 and st.position == pytest.approx(0.0125, abs=POS_TOL)
    host.cut()
    st = host.wait_idle(5.0)
    assert st.cuts == 1 and st.steps == 20000  # back where the cut started
    assert emu.requests[:3] == [b"1 MOVE 10.000*3F\n", b"2 HOME*1D\n", b"3 STATUS*07\n"]
    assert emu.replies[:2] == [b"1 ERR NOTHOMED*6A\n", b"2 OK*16\n"]
    assert b"MOVE 12.500*" in b"".join(emu.requests)
    assert emu.replies[-1] == encode(int(emu.requests[-1].split()[0]), "ST", "20000", "1", "0",
                                     "0", "1")


def test_board_refuses_bad_requests(emu, host):
    raw = serial.Serial(emu.port, timeout=0.5)
    raw.write(b"9 STATUS*00\n")  # wrong checksum
    assert raw.read_until(b"\n") == b"9 ERR BADCK*33\n" == encode(9, "ERR", "BADCK")
    raw.close()
    host.home()
    host.wait_idle(5.0)
    with pytest.raises(CutterRejected) as exc:
        host.move_to(0.040)  # beyond the 30 mm stroke
    assert exc.value.code == "RANGE"
    host.move_to(0.029)
    with pytest.raises(CutterRejected) as exc:
        host.cut()
    assert exc.value.code == "BUSY"


def test_garbled_reply_is_retransmitted_without_second_cut(emu, host):
    host.home()
    host.wait_idle(5.0)
    emu.garble_replies(1)
    host.cut()  # the first OK arrives garbled; the same SEQ is sent again and replayed
    st = host.wait_idle(5.0)
    assert host.retransmissions == 1
    assert st.cuts == 1
    emu.garble_replies(10)
    t0 = time.monotonic()
    with pytest.raises(CutterGarbledFault, match="3 garbled replies"):
        host.status()
    # upper bounds on wall time in this file prove "no hang" only: generous (10 s) so a loaded
    # machine (8 engineers on 2 cores) does not fail them; the fault type proves the cause
    assert time.monotonic() - t0 < 10.0  # no hang (the garbled lines arrive at once)


def test_stall_fault(emu, host):
    host.home()
    host.wait_idle(5.0)
    emu.inject_stall(15.0)
    host.move_to(0.025)
    with pytest.raises(CutterStallFault, match="stall at 15.000 mm"):
        host.wait_idle(5.0)
    st = host.status()
    assert st.fault == 1 and not st.homed and not st.busy
    with pytest.raises(CutterRejected) as exc:
        host.move_to(0.010)
    assert exc.value.code == "FAULT"
    host.clear()
    emu.inject_stall(None)
    host.home()
    assert host.wait_idle(5.0).homed


def test_endstop_not_found(emu, host):
    emu.endstop_ok = False
    host.home()
    t0 = time.monotonic()
    with pytest.raises(CutterEndstopFault):
        host.wait_idle(5.0)
    # 35 mm (stroke + 5) of homing at 200 mm/s: ~0.18 s; the bound is the wait's own 5 s
    # timeout (the endstop fault, not a timeout, ended the wait), generous under load
    assert time.monotonic() - t0 < 5.0


def test_silent_board_times_out(emu, host):
    emu.go_silent(True)
    t0 = time.monotonic()
    with pytest.raises(CutterTimeoutFault, match="3 tries"):
        host.status()
    dt = time.monotonic() - t0
    # the lower bound proves the 3 tries x 0.2 s timeouts happened; the upper one only "no
    # hang" (generous: scheduling on a loaded machine)
    assert 0.55 < dt < 10.0


def test_unplug_and_replug(emu, host):
    host.home()
    host.wait_idle(5.0)
    emu.unplug()
    t0 = time.monotonic()
    with pytest.raises(CutterUnpluggedFault):
        host.status()
    assert time.monotonic() - t0 < 10.0  # no hang (generous upper bound: loaded machine)
    emu.replug()
    with CutterHost(emu.port, timeout=0.2) as h2:
        st = h2.status()
        assert not st.homed  # the board reset on replug
    emu.unplug()
    with pytest.raises(CutterUnpluggedFault, match="cannot open"):
        CutterHost(emu.port, timeout=0.2)


def _cutter_sim(backend, realtime: bool = False):
    b = DiagramBuilder()
    cs = b.AddSystem(CutterSystem(backend))
    sim = Simulator(b.Build())
    ctx = cs.GetMyContextFromRoot(sim.get_mutable_context())
    cs.get_input_port(0).FixValue(ctx, [math.nan, 0.0, 0.0, 0.0])
    if realtime:
        sim.set_target_realtime_rate(1.0)
    sim.Initialize()
    return sim, cs, ctx


def test_cutter_system_simulated_home_move_cut():
    p = CutterParams()
    sim, cs, ctx = _cutter_sim(SimCutterBackend(p, start=0.010))
    sim.AdvanceTo(6.0)  # homing 10 mm at 2 mm/s: 5 s
    st = cs.get_output_port(0).Eval(ctx)
    assert st[1] == 1.0 and abs(st[0]) < POS_TOL and st[3] == CUTTER_OK
    cs.get_input_port(0).FixValue(ctx, [0.012, 0.0, 0.0, 0.0])
    sim.AdvanceTo(7.0)
    assert cs.get_output_port(0).Eval(ctx)[2] == 1.0  # busy
    sim.AdvanceTo(12.0)  # 12 mm at 2.5 mm/s: 4.8 s
    cs.get_input_port(0).FixValue(ctx, [0.012, 1.0, 0.0, 0.0])
    sim.AdvanceTo(14.0)
    st = cs.get_output_port(0).Eval(ctx)
    assert st[2] == 1.0 and st[0] > 0.012  # on the way to the 28 mm cut-through position
    sim.AdvanceTo(26.0)  # 2 x 16 mm at 2.5 mm/s: 12.8 s
    st = cs.get_output_port(0).Eval(ctx)
    assert st[4] == 1.0 and st[2] == 0.0 and abs(st[0] - 0.012) < POS_TOL
    # the same context simulated again from a clone gives the same status (state in Context)
    c2 = sim.get_context().Clone()
    s2 = Simulator(sim.get_system(), c2)
    s2.Initialize(InitializeParams(suppress_initialization_events=True))  # no second homing
    s2.AdvanceTo(27.0)
    sim.AdvanceTo(27.0)
    np.testing.assert_allclose(cs.get_output_port(0).Eval(cs.GetMyContextFromRoot(c2)),
                               cs.get_output_port(0).Eval(ctx), atol=1e-12)  # same arithmetic


def test_cutter_system_simulated_faults_latch_and_clear():
    sim, cs, ctx = _cutter_sim(SimCutterBackend(start=0.010, stall_at=0.005))
    sim.AdvanceTo(1.0)
    sim.AdvanceTo(6.0)  # homing from 10 mm jams at 5 mm (2.5 s)
    code, why = cs.fault(ctx)
    assert code == CUTTER_STALL and "STOP sent" in why and why.count("STOP") == 1
    assert cs.get_output_port(0).Eval(ctx)[3] == CUTTER_STALL
    cs.get_input_port(0).FixValue(ctx, [0.012, 1.0, 0.0, 0.0])  # requests while latched: dropped
    sim.AdvanceTo(7.0)
    assert cs.get_output_port(0).Eval(ctx)[4] == 0.0
    sim2, cs2, ctx2 = _cutter_sim(SimCutterBackend(start=0.010, endstop_ok=False))
    sim2.AdvanceTo(20.0)  # 35 mm at 2 mm/s = 17.5 s
    assert cs2.fault(ctx2)[0] == CUTTER_ENDSTOP
    sim3, cs3, ctx3 = _cutter_sim(SimCutterBackend(start=0.010), )
    cs3.get_input_port(0).FixValue(ctx3, [0.050, 0.0, 0.0, 0.0])  # outside the stroke
    sim3.AdvanceTo(6.0)
    code, why = cs3.fault(ctx3)
    assert code == CUTTER_REJECTED and "RANGE" in why
    cs3.get_input_port(0).FixValue(ctx3, [0.050, 0.0, 1.0, 1.0])  # clear + home
    sim3.AdvanceTo(6.2)
    assert cs3.fault(ctx3)[0] == CUTTER_OK


def test_cutter_system_on_emulated_board(emu):
    sim, cs, ctx = _cutter_sim(SerialCutterBackend(emu.port, timeout=0.2), realtime=True)
    sim.AdvanceTo(0.3)  # homing 6 mm at 200 mm/s
    assert cs.get_output_port(0).Eval(ctx)[1] == 1.0
    cs.get_input_port(0).FixValue(ctx, [0.0125, 1.0, 0.0, 0.0])
    sim.AdvanceTo(1.0)
    st = cs.get_output_port(0).Eval(ctx)
    assert st[4] == 1.0 and abs(st[0] - 0.0125) < POS_TOL and st[3] == CUTTER_OK
    assert b"MOVE 12.500*" in b"".join(emu.requests)
    emu.unplug()
    t0 = time.monotonic()
    sim.AdvanceTo(1.3)
    # no hang: 0.3 s of real-time simulation; generous upper bound (loaded machine)
    assert time.monotonic() - t0 < 10.0
    st = cs.get_output_port(0).Eval(ctx)
    assert st[3] == CUTTER_UNPLUGGED and st[5] == 0.0
    assert "unplugged" in cs.fault(ctx)[1]
    cs.backend.close()


def test_emulator_command_line_in_another_process():
    import json
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "ura.systems.hardware.cutter_emulator",
                             "--duration", "2", "--feed", "200", "--homing-feed", "200"],
                            stdout=subprocess.PIPE, text=True)
    try:
        port = json.loads(proc.stdout.readline())["port"]
        with CutterHost(port, timeout=0.5) as h:
            h.home()
            h.wait_idle(2.0)
            h.cut()
            assert h.wait_idle(2.0).cuts == 1
        out, _ = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["cuts"] == 1 and summary["homed"] and summary["fault"] == 0


def test_make_cutter_backend(emu):
    from ura.systems.hose.cutter import make_cutter_backend

    assert isinstance(make_cutter_backend(None, stall_at=0.005), SimCutterBackend)
    be = make_cutter_backend(emu.port, timeout=0.2)
    assert isinstance(be, SerialCutterBackend)
    with pytest.raises(ValueError, match="serial port"):
        make_cutter_backend(emu.port, stall_at=0.005)
