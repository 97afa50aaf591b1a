"""Plots of a climb plan: the paper's Fig. 1 view and per-leg torque and mu_c curves (Fig. 5).

Matplotlib only, drawn off screen (Agg); every function returns the figure and saves it when given
a path.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from planner.climb import ClimbPlan  # noqa: E402
from planner.legs import LEFT_LEGS, LEG_NAMES  # noqa: E402
from planner.model.rotation import rotation_matrix  # noqa: E402
from planner.model.stance import contact_frames  # noqa: E402

LEG_COLORS = ("tab:red", "tab:orange", "tab:brown", "tab:blue", "tab:cyan", "tab:purple")


def _draw_walls(ax, plan: ClimbPlan) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    for region in plan.terrain.regions:
        color = "tab:red" if region.wall == "left" else "tab:blue"
        ax.add_collection3d(Poly3DCollection([region.vertices], alpha=0.08, facecolor=color,
                                             edgecolor=color, linewidths=0.5))


def _hexagon(plan: ClimbPlan, com: np.ndarray, rpy: np.ndarray) -> np.ndarray:
    hips = plan.params.hip_positions()
    order = [0, 1, 2, 5, 4, 3, 0]  # around the body: LF, LM, LB, RB, RM, RF
    return com + hips[order] @ rotation_matrix(rpy).T


def _draw_cone(ax, toe: np.ndarray, normal: np.ndarray, mu: float, length: float) -> None:
    frame = contact_frames(normal[None])[0]
    angles = np.linspace(0, 2 * np.pi, 25)
    circle = np.cos(angles)[:, None] * frame[1] + np.sin(angles)[:, None] * frame[2]
    rim = toe + length * (frame[0] + mu * circle)
    ax.plot(*rim.T, color="red", lw=0.6)
    for k in range(0, 24, 6):
        ax.plot(*np.stack([toe, rim[k]]).T, color="red", lw=0.6)


def plot_postures(plan: ClimbPlan, ax=None, detail_instants=None, longest_arrow: float = 0.25):
    """Toes on both walls over the rounds, body hexagons, and forces with friction cones at a few
    instants (default: the first, middle and last push instant); the largest force drawn is
    ``longest_arrow`` [m] long."""
    if ax is None:
        ax = plt.figure(figsize=(7, 8)).add_subplot(projection="3d")
    _draw_walls(ax, plan)
    for j in range(len(plan.com)):
        hexagon = _hexagon(plan, plan.com[j], plan.rpy[j])
        ax.plot(*hexagon.T, color="0.3", lw=1.0)
        left, right = plan.toes[j, list(LEFT_LEGS)], plan.toes[j, 3:]
        ax.scatter(*left.T, color="tab:red", s=12)
        ax.scatter(*right.T, color="tab:blue", s=12)
    ax.plot(*plan.com.T, color="k", lw=1.5, label="COM")
    pushes = [k for k, kind in enumerate(plan.instant_kind) if kind == "push"]
    if detail_instants is None and pushes:
        detail_instants = [pushes[0], pushes[len(pushes) // 2], pushes[-1]]
    detail_instants = list(detail_instants or [])
    largest = max((np.linalg.norm(plan.forces[k], axis=1).max() for k in detail_instants), default=1.0)
    for k in detail_instants:
        for leg in np.flatnonzero(plan.in_stance[k]):
            toe, force = plan.instant_toes[k, leg], plan.forces[k, leg]
            ax.quiver(*toe, *(force * longest_arrow / max(largest, 1e-9)), color="navy", lw=1.2)
            _draw_cone(ax, toe, plan.normals[k, leg], plan.mu[k, leg], 0.08)
        ax.plot(*_hexagon(plan, plan.instant_com[k], plan.instant_rpy[k]).T, color="navy", lw=1.5)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"{plan.terrain.name}: {plan.rounds} rounds ({plan.status})")
    low, high = plan.toes.reshape(-1, 3).min(axis=0), plan.toes.reshape(-1, 3).max(axis=0)
    centre, half = (low + high) / 2, (high - low).max() / 2 + 0.1
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    return ax


def plot_safety_curves(plan: ClimbPlan, axes=None, simulated: dict | None = None):
    """Per-leg largest joint torque and mu_c over the instants, with their failure lines.

    ``simulated`` may hold ``{"time_index": (T,), "tau_c": (T, 6), "mu_c": (T, 6)}`` measured in
    simulation on the same instant axis (fractional instant index), drawn in black.
    """
    if axes is None:
        _, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    index = np.arange(plan.n_instants)
    tau_ax, mu_ax = axes
    for leg, name in enumerate(LEG_NAMES):
        tau_ax.plot(index, plan.tau_c_per_leg[:, leg], color=LEG_COLORS[leg], label=name)
        mu_ax.plot(index, plan.mu_c_per_leg[:, leg], color=LEG_COLORS[leg], label=name)
        if simulated is not None:
            style = dict(color=LEG_COLORS[leg], lw=0.6, ls=":")
            tau_ax.plot(simulated["time_index"], simulated["tau_c"][:, leg], **style)
            mu_ax.plot(simulated["time_index"], simulated["mu_c"][:, leg], **style)
    tau_ax.axhline(plan.params.tau_max, color="red", ls="--", label="tau_max (failure)")
    mu = float(np.max(plan.mu)) if plan.mu.size else 1.0
    mu_ax.axhline(mu, color="red", ls="--", label="mu (failure)")
    mu_ax.axhline(mu / plan.force_settings.s_mu, color="green", ls=":", label="mu / S_mu")
    for k, kind in enumerate(plan.instant_kind):
        if kind == "lift":
            for ax in axes:
                ax.axvspan(k - 0.5, k + 0.5, color="0.92", lw=0)
    tau_ax.set_ylabel("max |tau| of the leg [N m]")
    mu_ax.set_ylabel("mu_c")
    mu_ax.set_xlabel("instant (grey: one leg lifted)")
    tau_ax.legend(ncol=4, fontsize=7)
    mu_ax.legend(ncol=4, fontsize=7)
    return axes


def save_figure(fig, path: str | Path, dpi: int = 110) -> Path:
    """Lay ``fig`` out, write it to ``path`` (its folder made if needed) and close it; returns the path."""
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def plot_plan(plan: ClimbPlan, path: str | Path | None = None):
    """Both views side by side; saved to ``path`` when given."""
    fig = plt.figure(figsize=(15, 7))
    grid = fig.add_gridspec(2, 2, width_ratios=(1, 1.3))
    plot_postures(plan, fig.add_subplot(grid[:, 0], projection="3d"))
    plot_safety_curves(plan, [fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])])
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)
    return fig
