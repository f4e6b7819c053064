"""PNG figures of the paper (Figs. 5–11) per controller, a comparison chart and flip GIFs."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter

from controllers.rollout import Trajectory
from quad_env import QuadrotorParams
from quad_env.sim.dynamics import QUAT, ROTORS
from quad_env.sim.rotations import body_z_axis, quat_to_matrix, quat_to_rpy

DPI = 110


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _sphere(ax) -> None:
    u, v = np.mgrid[0 : 2 * np.pi : 30j, 0 : np.pi : 15j]
    ax.plot_wireframe(
        np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v), color="0.85", linewidth=0.4
    )
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")


def fig5_rpy(tr: Trajectory, name: str, folder: Path) -> Path:
    """Fig. 5: roll, pitch, yaw and their references (paper test 1)."""
    rpy = np.degrees(quat_to_rpy(tr.state[:, QUAT]))
    ref = np.degrees(quat_to_rpy(tr.q_ref))
    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    for i, (ax, label) in enumerate(zip(axes, ("roll", "pitch", "yaw"), strict=True)):
        ax.plot(tr.t, ref[:, i], "k--", lw=1, label="reference")
        ax.plot(tr.t, rpy[:, i], lw=1.2, label=name)
        ax.set_ylabel(f"{label} (deg)")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(f"{name}: RPY angles and reference (paper Fig. 5)", fontsize=10)
    return _save(fig, folder / f"{name}_fig5_rpy.png")


def _axis_path(tr: Trajectory, name: str, folder: Path, file: str, title: str) -> Path:
    fig = plt.figure(figsize=(5.5, 5))
    ax = fig.add_subplot(projection="3d")
    _sphere(ax)
    ref = body_z_axis(tr.q_ref)
    got = body_z_axis(tr.state[:, QUAT])
    ax.plot(*ref.T, "k--", lw=1, label="reference")
    ax.plot(*got.T, lw=1.5, label=name)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    return _save(fig, folder / file)


def fig6_e3(tr: Trajectory, name: str, folder: Path) -> Path:
    """Fig. 6: path of the body z axis (R e3) and of its reference, paper test 1."""
    return _axis_path(
        tr,
        name,
        folder,
        f"{name}_fig6_e3_path.png",
        f"{name}: body z axis during tracking (paper Fig. 6)",
    )


def _unwrapped_roll(q: np.ndarray) -> np.ndarray:
    rot = quat_to_matrix(q)
    return np.degrees(np.unwrap(np.arctan2(rot[:, 2, 1], rot[:, 1, 1])))


def fig7_roll(tr: Trajectory, name: str, folder: Path) -> Path:
    """Fig. 7: roll angle (unwrapped) and its reference during the flip."""
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.plot(tr.t, _unwrapped_roll(tr.q_ref), "k--", lw=1, label="reference")
    ax.plot(tr.t, _unwrapped_roll(tr.state[:, QUAT]), lw=1.2, label=name)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("roll (deg)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{name}: roll during the flip (paper Fig. 7)", fontsize=10)
    return _save(fig, folder / f"{name}_fig7_roll.png")


def fig8_rotation(tr: Trajectory, name: str, folder: Path) -> Path:
    """Fig. 8: the body z axis turning about x during the flip."""
    return _axis_path(
        tr,
        name,
        folder,
        f"{name}_fig8_flip_axis.png",
        f"{name}: body z axis during the flip (paper Fig. 8)",
    )


def fig9_altitude(tr: Trajectory, name: str, folder: Path) -> Path:
    """Fig. 9: altitude, its reference and the vertical velocity during the flip."""
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.plot(tr.t, tr.z_ref, "k--", lw=1, label="z reference")
    ax.plot(tr.t, tr.state[:, 2], "-.", lw=1.2, label="z (m)")
    ax.plot(tr.t, tr.state[:, 5], lw=1.2, label="v_z (m/s)")
    ax.set_xlabel("t (s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{name}: altitude and vertical velocity (paper Fig. 9)", fontsize=10)
    return _save(fig, folder / f"{name}_fig9_altitude.png")


def fig10_rotors(tr: Trajectory, name: str, folder: Path) -> Path:
    """Fig. 10: rotor nominal speeds ω_i/ω_max."""
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ratio = tr.state[:, ROTORS] / tr.omega_max
    for i in range(4):
        ax.plot(tr.t, ratio[:, i], lw=1, label=f"ω{i + 1}/ω_max")
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("t (s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=4)
    ax.set_title(f"{name}: rotor nominal speeds (paper Fig. 10)", fontsize=10)
    return _save(fig, folder / f"{name}_fig10_rotors.png")


def fig11_inputs(tr: Trajectory, name: str, folder: Path) -> Path:
    """Fig. 11: nominal inputs T = f/(kt ω²max), G1..G3 = Γ/(kt L ω²max), Γz/(kc ω²max)."""
    s = (tr.state[:, ROTORS] / tr.omega_max) ** 2
    t_nom = s.sum(axis=1)
    g1 = s[:, 0] + s[:, 1] - s[:, 2] - s[:, 3]
    g2 = -s[:, 0] + s[:, 1] + s[:, 2] - s[:, 3]
    g3 = -s[:, 0] + s[:, 1] - s[:, 2] + s[:, 3]
    fig, ax = plt.subplots(figsize=(7, 3.2))
    for series, label in ((t_nom, "T"), (g1, "G1"), (g2, "G2"), (g3, "G3")):
        ax.plot(tr.t, series, lw=1, label=label)
    ax.set_xlabel("t (s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=4)
    ax.set_title(f"{name}: nominal inputs (paper Fig. 11)", fontsize=10)
    return _save(fig, folder / f"{name}_fig11_inputs.png")


def comparison_chart(summary: dict[str, dict[str, dict[str, float]]], folder: Path) -> Path:
    """Success rate, RMS attitude error and altitude loss per scenario and controller, each
    bar with its 95 % interval (Wilson for the success rate, bootstrap for the means)."""
    scenarios = list(summary)
    names = sorted({c for s in summary.values() for c in s})
    # wider with more scenarios, so that each keeps room for its bars and its label
    fig, axes = plt.subplots(3, 1, figsize=(max(9.0, 0.55 * len(scenarios)), 8.5), sharex=True)
    width = 0.8 / max(len(names), 1)
    x = np.arange(len(scenarios))
    panels = (
        ("success_rate", "success", "success rate"),
        ("rms_error_deg_mean", "rms_error_deg", "RMS error (deg)"),
        ("altitude_loss_m_mean", "altitude_loss_m", "altitude loss (m)"),
    )
    for ax, (key, stem, label) in zip(axes, panels, strict=True):
        for i, name in enumerate(names):
            cells = [summary[s].get(name, {}) for s in scenarios]
            vals = np.array([c.get(key, np.nan) for c in cells])
            low = np.array([c.get(f"{stem}_ci_low", np.nan) for c in cells])
            high = np.array([c.get(f"{stem}_ci_high", np.nan) for c in cells])
            err = np.nan_to_num(np.stack([vals - low, high - vals]), nan=0.0).clip(min=0.0)
            ax.bar(
                x + (i - (len(names) - 1) / 2) * width, vals, width, label=name, yerr=err,
                capsize=2, error_kw={"elinewidth": 0.8},
            )  # fmt: skip
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, axis="y")
    axes[1].set_yscale("symlog", linthresh=1.0)
    axes[0].legend(fontsize=8, ncol=len(names), loc="lower left", bbox_to_anchor=(0.0, 1.0))
    axes[-1].set_xticks(x, scenarios, rotation=40, ha="right", rotation_mode="anchor")
    fig.suptitle("comparison of controllers", fontsize=10)
    return _save(fig, folder / "comparison.png")


def flip_gif(
    tr: Trajectory, name: str, folder: Path, start: float = 0.3, end: float = 1.9, every: int = 3
) -> Path:
    """Animated GIF of the body axes during the paper flip, the reference ghosted."""
    arm = QuadrotorParams().L * 4
    keep = np.flatnonzero((tr.t >= start) & (tr.t <= end))[::every]
    fig = plt.figure(figsize=(3.6, 3.6))
    ax = fig.add_subplot(projection="3d")

    def draw(k: int):
        ax.cla()
        ax.set_xlim(-1, 1)
        ax.set_ylim(-1, 1)
        ax.set_zlim(-1, 1)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_zticks([])
        i = keep[k]
        for rot, alpha, lw in (
            (quat_to_matrix(tr.q_ref[i]), 0.25, 4),
            (quat_to_matrix(tr.state[i, QUAT]), 1.0, 2.5),
        ):
            for axis, colour in ((0, "tab:red"), (1, "tab:green"), (2, "tab:blue")):
                tip = rot[:, axis] * (arm if axis < 2 else 0.8)
                ax.plot([0, tip[0]], [0, tip[1]], [0, tip[2]], color=colour, alpha=alpha, lw=lw)
        ax.set_title(f"{name}  t = {tr.t[i]:.2f} s", fontsize=9)
        return []

    anim = FuncAnimation(fig, draw, frames=len(keep), blit=False)
    path = folder / f"{name}_paper_flip.gif"
    anim.save(path, writer=PillowWriter(fps=15), dpi=60)
    plt.close(fig)
    return path
