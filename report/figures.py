"""The report's figures (the paper's Figs. 5-18 for our runs), each a matplotlib figure
from the runs' CSV columns; `make_report.py` saves them. Importing this module sets
matplotlib's headless backend and the report's plot style.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

UNITS = {"x": "m", "y": "m", "z": "m", "psi": "rad", "u": "m/s", "v": "m/s", "w": "m/s", "r": "rad/s"}
NAMES = {"etqmpc": "ETQMPC", "mpc": "MPC", "bsc": "BSC"}
COLORS = {"ref": "black", "hov": "tab:gray", "etqmpc": "tab:red", "mpc": "tab:blue", "bsc": "tab:green"}
# SPEC §9: the HOV dock's initial pose and body velocity.
HOV_POSE0 = (8.0, 4.0, 3.0, math.pi / 3)
HOV_SPEED = 0.5

plt.rcParams.update({
    "figure.dpi": 100, "savefig.dpi": 100, "font.size": 11, "axes.titlesize": 12,
    "axes.labelsize": 11, "legend.fontsize": 10, "axes.grid": True, "grid.alpha": 0.3,
})


def hov_track(t: np.ndarray) -> np.ndarray:
    x0, y0, z0, psi = HOV_POSE0
    return np.stack([x0 + HOV_SPEED * t * math.cos(psi), y0 + HOV_SPEED * t * math.sin(psi),
                     np.full_like(t, z0)], axis=1)


def fig_3d(runs, case):
    any_run = next(iter(runs.values()))
    t = any_run["t"]
    hov = hov_track(t)
    fig = plt.figure(figsize=(10, 7.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(hov[:, 0], hov[:, 1], hov[:, 2], color=COLORS["hov"], lw=3, label="HOV dock origin O")
    ax.plot(any_run["ref_x"], any_run["ref_y"], any_run["ref_z"], "--", color=COLORS["ref"], lw=2,
            label="reference $X_d$")
    for c, r in runs.items():
        ax.plot(r["x"], r["y"], r["z"], color=COLORS[c], lw=1.5, label=f"UUV, {NAMES[c]}")
    ax.scatter([0], [0], [0], color="k", marker="o", s=30, label="UUV start")
    ax.scatter(hov[-1:, 0], hov[-1:, 1], hov[-1:, 2], color=COLORS["hov"], marker="s", s=40,
               label=f"HOV at t = {t[-1]:.0f} s")
    ax.set_xlabel("x north (m)")
    ax.set_ylabel("y east (m)")
    ax.set_zlabel("z down (m)")
    ax.invert_zaxis()
    ax.set_title(f"Case {case}: 3D trajectories (NED, z down)")
    ax.legend(loc="upper left")
    return fig


def fig_channels(runs, names, title, units, ref_prefix="ref_", shade_td=None):
    fig, axes = plt.subplots(len(names), 1, figsize=(11, 2.4 * len(names)), sharex=True)
    for ax, n in zip(axes, names):
        first = next(iter(runs.values()))
        if ref_prefix and f"{ref_prefix}{n}" in first:
            ax.plot(first["t"], first[f"{ref_prefix}{n}"], "--", color=COLORS["ref"], lw=1.8,
                    label="reference")
        for c, r in runs.items():
            ax.plot(r["t"], r[n], color=COLORS[c], lw=1.0, label=NAMES[c], alpha=0.85)
        ax.set_ylabel(f"{n} ({units[n]})")
    axes[0].set_title(title)
    axes[0].legend(loc="best", ncol=4)
    axes[-1].set_xlabel("time t (s)")
    fig.tight_layout()
    return fig


def fig_errors(runs, case):
    names = ["x", "y", "z", "psi"]
    fig, axes = plt.subplots(len(names), 1, figsize=(11, 2.1 * len(names)), sharex=True)
    for ax, n in zip(axes, names):
        for c, r in runs.items():
            e = r[n] - r[f"ref_{n}"]
            if n == "psi":
                e = (e + np.pi) % (2 * np.pi) - np.pi
            ax.plot(r["t"], e, color=COLORS[c], lw=1.0, label=NAMES[c], alpha=0.85)
        ax.set_ylabel(f"{n} − {n}_d ({UNITS[n]})")
    axes[0].set_title(f"Case {case}: position tracking error X − X_d")
    axes[0].legend(loc="best", ncol=3)
    axes[-1].set_xlabel("time t (s)")
    fig.tight_layout()
    return fig


def fig_thrust(r, case):
    fig, axes = plt.subplots(3, 2, figsize=(11, 7.5), sharex=True, sharey=True)
    for i, ax in enumerate(axes.T.flat):
        ax.plot(r["t"], r[f"u{i + 1}"], color=COLORS["etqmpc"], lw=0.7)
        ax.set_ylabel(f"T{i + 1} (N)")
        ax.set_ylim(-560, 560)
    for ax in axes[-1]:
        ax.set_xlabel("time t (s)")
    fig.suptitle(f"Case {case}: ETQMPC thruster commands U1-U6 (bound ±500 N)")
    fig.tight_layout()
    return fig


def fig_trigger(r, case):
    t, trig, local = r["t"], r["triggered"] > 0.5, r["local_mode"] > 0.5
    ti = t[trig]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(11, 5.5), sharex=True,
                                 gridspec_kw={"height_ratios": [1, 2]})
    a1.vlines(ti, 0, 1, color=COLORS["etqmpc"], lw=0.6, label=f"NMPC solve ({len(ti)})")
    if local.any():
        a1.fill_between(t, 0, 1, where=local, color="tab:orange", alpha=0.3, step="post",
                        label=f"dual-mode local law ({int(local.sum())} ticks)")
    a1.set_yticks([])
    a1.set_ylabel("trigger")
    a1.legend(loc="upper left", ncol=2)
    a1.set_title(f"Case {case}: ETQMPC trigger instants and intervals")
    if len(ti) > 1:
        a2.plot(ti[1:], np.diff(ti), "o", color=COLORS["etqmpc"], ms=3)
    a2.set_ylabel("interval to previous solve (s)")
    a2.set_xlabel("time t (s)")
    fig.tight_layout()
    return fig


def fig_sigma(sweep, case, mpc_solves):
    rows = sorted(sweep["rows"], key=lambda r: r["sigma"])
    s = [r["sigma"] for r in rows]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    a1.plot(s, [r["solves"] for r in rows], "o-", color=COLORS["etqmpc"])
    if mpc_solves:
        a1.axhline(mpc_solves, color=COLORS["mpc"], ls="--", label="MPC (a solve every tick)")
    a1.set_xscale("log")
    a1.set_xlabel("trigger level σ (-)")
    a1.set_ylabel("NMPC solves in the run (-)")
    a1.legend()
    a1.set_title(f"Case {case}: solves against σ")
    a2.plot(s, [r["mse_position_mean"] for r in rows], "o-", label="position MSE (mean x, y, z, ψ)")
    a2.plot(s, [r["mse_velocity_mean"] for r in rows], "s-", label="velocity MSE (mean u, v, w, r)")
    a2.set_xscale("log")
    a2.set_yscale("log")
    a2.set_xlabel("trigger level σ (-)")
    a2.set_ylabel("MSE (m², rad², (m/s)², (rad/s)²)")
    a2.legend()
    a2.set_title(f"Case {case}: MSE against σ")
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------------- tables
