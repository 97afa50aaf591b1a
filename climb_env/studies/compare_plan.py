"""Planned against simulated: the expert's torques, friction use and normal forces in the simulator
next to the plan's (the paper's Fig. 5), as ``python -m climb_env compare-plan`` prints and plots.
"""

from __future__ import annotations

import numpy as np

from climb_env.env import TwoWallClimbEnv
from planner import ClimbPlan, critical_friction


def _normal_components(forces: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``n_i . f_i`` of each toe, (6,) [N], for forces and inward wall normals (6, 3)."""
    return np.einsum("lj,lj->l", forces, normals)


def simulate_against_plan(env: TwoWallClimbEnv, seed: int = 0) -> dict:
    """Play the expert and record, per control step, each leg's largest |servo torque| [N m],
    mu_c of the loaded stance toes (NaN otherwise), measured normal force [N] and the normal force
    the step commanded [N] (the expert's forces at the measured stance: the plan's, made safe there,
    or with ``expert_tracks_plan`` off the force planner's optimum there), with the step's instant
    and its position on the plan's instant axis (instant k spans k - 0.5 .. k + 0.5), and the
    episode's last ``info``."""
    env.reset(seed=seed)
    controller = env.controller
    rows = {"time_index": [], "tau_c": [], "mu_c": [], "normal": [], "commanded": [], "instant": [],
            "phase": []}
    done, info = False, {}
    while not done:
        _, _, terminated, truncated, info = env.step(env.expert_action())
        done = terminated or truncated
        command = env.command
        segment = controller.segment_at(command.step)
        first = controller.instant_start(command.instant)
        last = max(s.start + s.steps for s in controller.segments if s.instant == command.instant
                   and s.phase != "settle")
        if segment.phase == "settle":
            continue
        contacts = env.sim.toe_contacts()
        normal = contacts.normal_magnitude
        loaded = command.in_stance & (normal >= env.settings.slip_load)
        mu_c = np.full(6, np.nan)
        friction = np.linalg.norm(contacts.friction, axis=1)
        mu_c[loaded] = [critical_friction(n, t) for n, t in zip(normal[loaded], friction[loaded])]
        rows["time_index"].append(command.instant - 0.5 + (command.step - first + 1) / (last - first))
        rows["tau_c"].append(env.sim.peak_torques.max(axis=1))
        rows["mu_c"].append(mu_c)
        rows["normal"].append(np.where(command.in_stance, normal, np.nan))
        commanded = _normal_components(controller.last_forces, command.normals)
        rows["commanded"].append(np.where(command.in_stance, commanded, np.nan))
        rows["instant"].append(command.instant)
        rows["phase"].append(command.phase)
    record = {k: np.array(v) for k, v in rows.items()}
    record["info"] = info
    return record


def agreement(plan: ClimbPlan, record: dict) -> dict:
    """Planned against simulated at the plan's instants: a lift instant is sampled in the middle of
    its ``move`` phase (leg in the air, body still), a push instant at its last step. The normal
    forces' relative error against the plan is split in two: the simulated against the commanded
    (how well execution realises a command) and the commanded against the plan (how far the expert
    chose to move from it), each over the same toes (planned above 5 N)."""
    picks = []
    for k, kind in enumerate(plan.instant_kind):
        steps = np.flatnonzero((record["instant"] == k) & (record["phase"] == ("move" if kind == "lift"
                                                                               else "push")))
        if len(steps):
            picks.append((k, steps[len(steps) // 2] if kind == "lift" else steps[-1]))
    errors, realised, chosen, mu_errors, tau_errors = [], [], [], [], []
    for k, row in picks:
        planned_normal = _normal_components(plan.forces[k], plan.normals[k])
        legs = plan.in_stance[k] & (planned_normal > 5.0)
        simulated, commanded = record["normal"][row, legs], record["commanded"][row, legs]
        errors += list(np.abs(simulated - planned_normal[legs]) / planned_normal[legs])
        pressed = commanded > 0.0   # a toe commanded 0 N (or NaN: not in the command's stance) has no ratio
        realised += list(np.abs(simulated[pressed] - commanded[pressed]) / commanded[pressed])
        known = np.isfinite(commanded)
        chosen += list(np.abs(commanded[known] - planned_normal[legs][known]) / planned_normal[legs][known])
        mu = record["mu_c"][row, legs]
        mu_errors += list(np.abs(mu[np.isfinite(mu)] - plan.mu_c_per_leg[k, legs][np.isfinite(mu)]))
        tau_errors += list(np.abs(record["tau_c"][row] - plan.tau_c_per_leg[k]))
    return {"instants": len(picks), "normal_median_relative_error": float(np.median(errors)),
            "normal_p90_relative_error": float(np.percentile(errors, 90)),
            "realised_median_relative_error": float(np.median(realised)),
            "realised_p90_relative_error": float(np.percentile(realised, 90)),
            "commanded_median_relative_error": float(np.median(chosen)),
            "commanded_p90_relative_error": float(np.percentile(chosen, 90)),
            "mu_c_median_abs_error": float(np.median(mu_errors)),
            "tau_c_median_abs_error": float(np.median(tau_errors)),
            "planned_max_tau_c": float(plan.tau_c_per_leg.max()),
            "simulated_max_tau_c": float(np.nanmax(record["tau_c"])),
            "planned_max_mu_c": float(plan.mu_c_per_leg.max()),
            "simulated_max_mu_c": float(np.nanmax(record["mu_c"]))}



def agreement_report(name: str, plan: ClimbPlan, record: dict, result: dict) -> str:
    """The lines ``compare-plan`` prints: the episode's end and the :func:`agreement` ``result``."""
    info = record["info"]
    return "\n".join((
        f"{name}: {plan.rounds} rounds, {plan.n_instants} instants; simulation: "
        f"{info.get('termination_reason', 'time limit')}",
        f"normal forces at {result['instants']} instants, simulated vs planned: median relative "
        f"error {100 * result['normal_median_relative_error']:.1f} % "
        f"(90th percentile {100 * result['normal_p90_relative_error']:.1f} %)",
        f"  of which simulated vs commanded {100 * result['realised_median_relative_error']:.1f} % "
        f"(90th percentile {100 * result['realised_p90_relative_error']:.1f} %), commanded vs planned "
        f"{100 * result['commanded_median_relative_error']:.1f} % "
        f"(90th percentile {100 * result['commanded_p90_relative_error']:.1f} %)",
        f"mu_c: median |sim - plan| {result['mu_c_median_abs_error']:.3f}; largest planned "
        f"{result['planned_max_mu_c']:.3f}, simulated {result['simulated_max_mu_c']:.3f} "
        f"(mu = {float(np.max(plan.mu)):.2f})",
        f"max joint torque per leg: median |sim - plan| {result['tau_c_median_abs_error']:.2f} N m; "
        f"largest planned {result['planned_max_tau_c']:.2f}, simulated {result['simulated_max_tau_c']:.2f} "
        f"N m (tau_max = {plan.params.tau_max:.0f} N m)"))


def plot_against_plan(plan: ClimbPlan, record: dict, path, title: str) -> None:
    """Per leg, the planned (solid) and simulated (dotted) largest joint torque and mu_c over the
    instants, written to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from planner.plots import plot_safety_curves  # imports matplotlib: only when plotting

    fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    plot_safety_curves(plan, axes, simulated=record)
    axes[0].set_title(f"{title}: planned (solid) and simulated (dotted) per leg")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
