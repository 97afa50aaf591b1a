"""Readable cvxpy formulations of the force planner and the projection: the test oracle.

An oracle on purpose written apart from the fast path: the whole-body stiffness model (eq. 3-6)
is spelled out here as the paper writes it, not through :mod:`planner.model.stiffness`, so that
a mistake in one does not hide in both. They follow the paper's statement variable for variable
(delta_com, f_i, delta_wall_i, tau_i, S_tau_inv: 61 variables with six stance legs) and are
rebuilt on every call, which is also the naive baseline ``bench/force_planner.py`` measures the
fast path against. The gauge freedom of (delta_com, delta_wall) (docs/ARCHITECTURE.md, Choices
the paper leaves open) is fixed by delta_com = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from planner.force.planner import ForceSettings
from planner.legs import N_LEGS
from planner.model.robot import Hexapod
from planner.model.rotation import skew
from planner.model.stance import Stance


@dataclass(frozen=True)
class ReferenceSolution:
    """status, forces (6, 3) [N], objective and the problem's sizes (variables, constraint rows)."""

    status: str
    forces: np.ndarray
    objective: float
    n_variables: int
    n_constraints: int


def _stance_data(hexapod: Hexapod, stance: Stance):
    legs = stance.legs
    jac = hexapod.jacobians(stance.joint_angles, stance.rotation_body_to_world)
    stiff = hexapod.limb_stiffnesses(stance.joint_angles, stance.rotation_body_to_world)
    return legs, jac, stiff, stance.toes_from_com(), stance.external_wrench(hexapod)


def _solve(objective, constraints: list, f: dict, solver: str) -> ReferenceSolution:
    """Minimise ``objective``; the forces of the legs in ``f`` (zero elsewhere) and the sizes."""
    problem = cp.Problem(cp.Minimize(objective), constraints)
    problem.solve(solver=solver)
    forces = np.zeros((N_LEGS, 3))
    if problem.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        for i, force in f.items():
            forces[i] = force.value
    return ReferenceSolution(problem.status, forces, float(problem.value),
                             problem.size_metrics.num_scalar_variables,
                             int(sum(c.size for c in constraints)))


def force_plan_reference(hexapod: Hexapod, stance: Stance, settings: ForceSettings | None = None,
                         solver: str = "CLARABEL") -> ReferenceSolution:
    """The paper's force planner (section IV-B) as written, solving what ``settings`` says with the
    same objective scaling, tie-break and force box as :class:`planner.force.ForcePlanner`."""
    settings = settings if settings is not None else ForceSettings()
    s_mu, min_s_tau, min_normal_force = settings.s_mu, settings.min_s_tau, settings.min_normal_force
    legs, jac, stiff, p, load = _stance_data(hexapod, stance)
    tau_max, weight = hexapod.params.tau_max, hexapod.params.weight
    delta_com = cp.Variable(6)
    s_tau_inv = cp.Variable()
    f = {i: cp.Variable(3) for i in legs}
    delta_wall = {i: cp.Variable(3) for i in legs}
    tau = {i: cp.Variable(3) for i in legs}
    constraints = [delta_com == 0]  # gauge: forces do not change under a common rigid motion
    wrench = load
    for i in legs:
        g_t = np.hstack([np.eye(3), skew(p[i]).T])  # [I P_i^T]
        constraints.append(f[i] == stiff[i] @ (delta_wall[i] - g_t @ delta_com))  # eq. 6
        wrench = wrench + cp.hstack([stiff[i] @ delta_wall[i], skew(p[i]) @ stiff[i] @ delta_wall[i]])
        constraints.append(tau[i] == jac[i].T @ f[i])
        n_i = stance.normals[i]
        normal = n_i @ f[i]
        constraints += [cp.abs(tau[i]) <= s_tau_inv * tau_max, normal >= min_normal_force,
                        cp.norm(f[i] - normal * n_i) <= stance.mu[i] / s_mu * normal]
        _, t1, t2 = stance.frames[i]
        if np.isfinite(settings.max_normal_force):
            constraints.append(normal <= settings.max_normal_force)
        if np.isfinite(settings.max_tangent_force):
            constraints += [cp.abs(t1 @ f[i]) <= settings.max_tangent_force,
                            cp.abs(t2 @ f[i]) <= settings.max_tangent_force]
    whole_body = sum(np.vstack([np.hstack([stiff[i], stiff[i] @ skew(p[i]).T]),
                                np.hstack([skew(p[i]) @ stiff[i], skew(p[i]) @ stiff[i] @ skew(p[i]).T])])
                     for i in legs)
    constraints += [whole_body @ delta_com == wrench, s_tau_inv >= 0, s_tau_inv <= 1 / min_s_tau]  # eq. 3
    objective = s_tau_inv - settings.normal_weight / weight * sum(stance.normals[i] @ f[i] for i in legs)
    objective = objective + settings.regularization / weight**2 / 2 * sum(cp.sum_squares(f[i]) for i in legs)
    return _solve(objective, constraints, f, solver)


def projection_reference(hexapod: Hexapod, stance: Stance, proposed: np.ndarray, s_mu: float,
                         s_tau: float, min_normal_force: float, solver: str = "CLARABEL"
                         ) -> ReferenceSolution:
    """The safety projection (nearest safe forces in least squares) as written."""
    legs, jac, _, p, load = _stance_data(hexapod, stance)
    tau_limit = hexapod.params.tau_max / s_tau
    f = {i: cp.Variable(3) for i in legs}
    constraints = [sum(f[i] for i in legs) == -load[:3],
                   sum(skew(p[i]) @ f[i] for i in legs) == -load[3:]]
    for i in legs:
        n_i = stance.normals[i]
        normal = n_i @ f[i]
        constraints += [cp.abs(jac[i].T @ f[i]) <= tau_limit, normal >= min_normal_force,
                        cp.norm(f[i] - normal * n_i) <= stance.mu[i] / s_mu * normal]
    objective = sum(cp.sum_squares(f[i] - proposed[i]) for i in legs)
    return _solve(objective, constraints, f, solver)
