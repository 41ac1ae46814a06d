"""Figures of the Real2Sim results (pyplot is imported inside each function; the caller or
the ``ura`` runner chooses the backend).

* :func:`plot_torque_fit`: measured vs identified torques per joint (thesis Fig. 3.7 / 3.11).
* :func:`plot_twin`: the twin's convergence (thesis Fig. 3.13 / 3.14): Eq. 3.19 per joint
  with rho, the damping and friction estimates against the hidden values, and the velocity
  traces (reference, robot through LCM, twin) at the start and at the end of the run.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np


def plot_torque_fit(t: np.ndarray, tau: np.ndarray, fits: dict[str, np.ndarray],
                    path: str | Path, joints: Sequence[int] = (0, 1, 3),
                    nominal: np.ndarray | None = None) -> Path:
    """Measured torques ``tau`` (N, n) [N m] against each fit in ``fits`` (name -> (N, n));
    optionally the nominal (unidentified) model. Writes a PNG; returns its path."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(joints), 1, figsize=(8, 2.2 * len(joints)), sharex=True)
    axes = np.atleast_1d(axes)
    for ax, j in zip(axes, joints, strict=True):
        ax.plot(t, tau[:, j], color="0.6", lw=2.5, label="measured (hidden robot + noise)")
        if nominal is not None:
            ax.plot(t, nominal[:, j], "k:", lw=1, label="nominal model")
        for (name, fit), style in zip(fits.items(), ("C3--", "C0-"), strict=False):
            rmse = np.sqrt(np.mean((fit[:, j] - tau[:, j]) ** 2))
            ax.plot(t, fit[:, j], style, lw=1, label=f"{name} (RMSE {rmse:.3f} N m)")
        ax.set_ylabel(f"tau_{j + 1} [N m]")
        ax.legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Identified torque models on the excitation (Eq. 3.17)")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_twin(result, path: str | Path, rho: float = 0.9) -> Path:
    """The digital twin's convergence from a :class:`~.twin.TwinResult`; writes a PNG."""
    import matplotlib.pyplot as plt

    n = result.hidden_damping.size
    fig, ax = plt.subplots(2, 2, figsize=(12, 7))
    t = result.log_t
    for j in range(n):
        ax[0, 0].plot(t, result.log_corr[:, j], lw=1, label=f"joint {j + 1}")
        ax[0, 1].semilogy(t, result.log_damping[:, j], f"C{j}-", lw=1)
        ax[0, 1].semilogy(t, result.log_friction[:, j], f"C{j}--", lw=1)
        ax[0, 1].axhline(result.hidden_damping[j], color=f"C{j}", lw=0.5, ls="-")
        ax[0, 1].axhline(result.hidden_friction[j], color=f"C{j}", lw=0.5, ls="--")
    ax[0, 0].axhline(rho, color="k", ls=":", label=f"rho = {rho}")
    if result.seconds_to_rho is not None:
        ax[0, 0].axvline(result.seconds_to_rho, color="k", lw=0.8)
    ax[0, 0].set(title="Eq. 3.19 over the last T = 200 samples", xlabel="t [s]",
                 ylim=(0.5, 1.02))
    ax[0, 0].legend(fontsize=7, ncol=2)
    ax[0, 1].set(title="damping [N m s/rad] (solid), friction [N m] (dashed); thin: hidden",
                 xlabel="t [s]")
    tr = result.traces
    if tr:
        tt = tr["t"]
        for a, (lo, hi), what in ((ax[1, 0], (0.0, 2.0), "start (nominal twin)"),
                                  (ax[1, 1], (tt[-1] - 2.0, tt[-1]), "end")):
            m = (tt >= lo) & (tt <= hi)
            for j in range(min(n, 3)):
                a.plot(tt[m], tr["reference"][m, j], f"C{j}:", lw=1)
                a.plot(tt[m], tr["robot"][m, j], f"C{j}-", lw=2, alpha=0.5)
                a.plot(tt[m], tr["twin"][m, j], f"C{j}--", lw=1)
            a.set(title=f"joints 1-3 at the {what}: reference (dotted), robot via LCM "
                        "(thick), twin (dashed)", xlabel="t [s]", ylabel="qd [rad/s]")
            a.title.set_fontsize(8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
