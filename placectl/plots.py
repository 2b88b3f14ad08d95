"""Figures for users (matplotlib, headless). Like the thesis's Fig. 8-8: demo vs DMP per DoF."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from placectl.dmp.plan import Planner
from placectl.schemas.convert_dmp import sequence_from_model
from placectl.schemas.encode import EncodeResult


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_encoding(result: EncodeResult, path: Path) -> None:
    """Demonstration and DMP reproduction per DoF with the segment boundaries as vertical lines."""
    plt = _pyplot()
    seq = sequence_from_model(result.sequence)
    plan = Planner.for_sequence(seq).plan(with_acc=False)
    demo = np.asarray(result.demo.positions)
    t = plan.t_s
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    for j, ax in enumerate(axes.T.ravel()):
        ax.plot(t, demo[:, j], color="0.6", lw=2.0, label="demonstration")
        ax.plot(t, plan.pos[0, :, j], color="C0", lw=1.0, label="DMP sequence")
        for b in plan.bounds[1:-1]:
            ax.axvline(t[b], color="C3", lw=0.8, ls="--")
        ax.set_ylabel(f"{seq.dofs[j]} [{seq.units[j]}]")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    rms = ", ".join(f"{k} {v:.1e}" for k, v in result.rms.items())
    fig.suptitle(f"{len(seq.segments)} DMPs, fit {seq.fit_method}; RMS {rms}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_learned(demo_pose: np.ndarray, initial, learned, path: Path) -> None:
    """Demonstration, initial DMPs and learned DMPs per DoF (as the thesis's Fig. 8-14)."""
    plt = _pyplot()
    a = Planner.for_sequence(initial).plan(with_acc=False)
    b = Planner.for_sequence(learned).plan(with_acc=False)
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    for j, ax in enumerate(axes.T.ravel()):
        ax.plot(a.t_s, demo_pose[:, j], color="0.6", lw=2.0, label="demonstration")
        ax.plot(a.t_s, a.pos[0, :, j], color="C1", lw=1.0, label="initial DMPs")
        ax.plot(b.t_s, b.pos[0, :, j], color="C0", lw=1.0, label="learned DMPs")
        for bound in a.bounds[1:-1]:
            ax.axvline(a.t_s[bound], color="C3", lw=0.8, ls="--")
        ax.set_ylabel(f"{initial.dofs[j]} [{initial.units[j]}]")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_cost_history(history, path: Path) -> None:
    """Best and current cost per iteration (as the thesis's cycle-cost plots, Fig. 5-3, 8-9)."""
    plt = _pyplot()
    it = [p.iteration for p in history]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(it, [p.current_cost for p in history], color="C1", lw=1.0, label="iteration's mean cost")
    ax.plot(it, [p.best_cost for p in history], color="C0", lw=1.5, label="best so far")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_xlabel("iteration")
    ax.set_ylabel("cost (Eq. 7-10)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_envelope(robustness, path: Path) -> None:
    """A robust job's envelope: the learned program's placed share against the scale of the declared
    uncertainty (schemas/result.py Robustness), the training and validation shares marked at 1x."""
    plt = _pyplot()
    scales = [row.scale for row in robustness.envelope]
    shares = [row.placed_share for row in robustness.envelope]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(scales, shares, "o-", color="C0", label=f"fresh worlds ({robustness.validation_worlds} per scale)")
    if robustness.train_placed_share is not None:
        ax.plot([1.0], [robustness.train_placed_share], "s", color="C1", label="training worlds (best candidate)")
    ax.axvline(1.0, color="0.6", lw=0.8, ls="--")
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("scale of the declared tolerance")
    ax.set_ylabel("placed share")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
