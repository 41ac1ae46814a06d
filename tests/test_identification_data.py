"""Recorded-trajectory files (CSV, npz) and the Panda status LCM log / live recorder."""

from __future__ import annotations

import lcm
import numpy as np
import pytest
from drake import lcmt_panda_command
from pydrake.lcm import DrakeLcm

from ura.systems.hardware.emulators import PandaLcmEmulator
from ura.systems.identification.data import (
    PandaStatusRecorder,
    Recording,
    RecordingFormatError,
    estimate_acceleration,
    load_recording,
    read_panda_status_log,
    save_recording,
)


def _recording(n: int = 2, N: int = 50) -> Recording:
    t = np.arange(N) * 0.01
    q = np.sin(t[:, None] * np.arange(1, n + 1))
    qd = np.cos(t[:, None] * np.arange(1, n + 1)) * np.arange(1, n + 1)
    return Recording(t, q, qd, 2.0 * qd, tuple(f"j{i}" for i in range(n)))


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_roundtrip(tmp_path, suffix):
    rec = _recording()
    back = load_recording(save_recording(rec, tmp_path / f"r{suffix}"))
    assert back.joint_names == rec.joint_names
    for k in ("t", "q", "qd", "tau"):  # csv writes repr(float): exact round trip
        np.testing.assert_allclose(getattr(back, k), getattr(rec, k), rtol=0, atol=1e-15)


def test_bad_csv_names_file_and_column(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("t,q_1,qd_1\n0,0,0\n")
    with pytest.raises(RecordingFormatError, match=r"bad\.csv.*missing column 'tau_1'"):
        load_recording(path)
    path.write_text("t,q_1,qd_1,tau_1\n0,0,0,0\n0.1,0,x,0\n")
    with pytest.raises(RecordingFormatError, match=r"bad\.csv: line 3, column 'qd_1'"):
        load_recording(path)
    path.write_text("t,q_1,qd_1,tau_1\n0,0,0,0\n0,0,0,0\n")
    with pytest.raises(RecordingFormatError, match=r"column 't' must be .*increasing"):
        load_recording(path)


def test_bad_npz_names_the_missing_array(tmp_path):
    path = tmp_path / "bad.npz"
    np.savez(path, t=np.arange(3.0), q=np.zeros((3, 1)), qd=np.zeros((3, 1)))
    with pytest.raises(RecordingFormatError, match=r"bad\.npz: missing array\(s\) \['tau'\]"):
        load_recording(path)
    np.savez(path, t=np.arange(3.0), q=np.zeros((3, 1)), qd=np.zeros((3, 2)),
             tau=np.zeros((3, 1)))
    with pytest.raises(RecordingFormatError, match="'qd' has 2 joints"):
        load_recording(path)


def test_acceleration_estimate_of_a_sine():
    t = np.arange(0, 2, 1e-3)
    rec = Recording(t, np.sin(3 * t), 3 * np.cos(3 * t), np.zeros_like(t))
    qdd = estimate_acceleration(rec, 0.05)[:, 0]
    # interior: a cubic Savitzky-Golay fit over 50 ms of a 3 rad/s sine is exact to ~1e-4
    np.testing.assert_allclose(qdd[100:-100], -9 * np.sin(3 * t[100:-100]), atol=1e-3)


def test_panda_status_live_recorder_and_lcm_log_agree(tmp_path):
    """A PandaLcmEmulator on memq:// publishes lcmt_panda_status; the live recorder and an
    LCM event log (lcm-logger's file format) written from the same channel read back the same."""
    url = "memq://"
    bus = DrakeLcm(url)
    emulator = PandaLcmEmulator(bus)
    recorder = PandaStatusRecorder(bus)
    log_path = tmp_path / "panda.lcmlog"
    log = lcm.EventLog(str(log_path), "w", overwrite=True)
    bus.Subscribe("PANDA_STATUS", lambda data: log.write_event(0, "PANDA_STATUS", data))
    for k in range(60):  # velocity commands at 1 kHz, answered in process with a status
        cmd = lcmt_panda_command()
        cmd.utime = 1000 * k
        cmd.num_joint_position = cmd.num_joint_torque = 0
        cmd.num_joint_velocity = 7
        cmd.joint_velocity = [0.2 * np.sin(0.05 * k)] * 7
        cmd.control_mode_expected = 2
        bus.Publish("PANDA_COMMAND", cmd.encode())
        bus.HandleSubscriptions(0)
        bus.HandleSubscriptions(0)  # the status the emulator published in the first
    log.close()
    assert emulator.num_commands == 60 and not emulator.rejections
    live = recorder.to_recording()
    from_log = read_panda_status_log(log_path)
    assert live.num_samples >= 55 and live.num_joints == 7
    np.testing.assert_allclose(from_log.t, live.t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(from_log.qd, live.qd, rtol=0, atol=1e-12)
    # the emulator integrates the commanded velocity: measured qd follows the command
    assert np.max(np.abs(live.qd[-1] - 0.2 * np.sin(0.05 * 59))) < 0.02
    with pytest.raises(RecordingFormatError, match="no message on channel 'NOPE'"):
        read_panda_status_log(log_path, channel="NOPE")
