"""The rows shared by the contact-force SOCPs (the force planner and the safety projection).

The problems are written in force space (the gauge-free form, docs/ARCHITECTURE.md, Choices the
paper leaves open) and solved through Clarabel's own API (:mod:`planner.conic`). They share one
description of a stance's constraints, written in each stance toe's contact frame
``y_i = C_i f_i = (f_n, f_t1, f_t2)``:

* equilibrium ``sum_i G_i C_i^T y_i = -[F_tot; M_tot]`` (eq. 3 summed: the gauge-free form),
* torques ``tau_i = J_i^T C_i^T y_i`` bounded elementwise,
* a minimum normal force ``f_n >= f_min``,
* the friction cone shrunk by S_mu: ``||(f_t1, f_t2)|| <= (mu / S_mu) f_n``.

The delta_wall commands are recovered afterwards from the forces (:mod:`planner.model.stiffness`).

Each problem is a :class:`~planner.conic.ClarabelProblem` built once per stance mask with a fixed
sparsity pattern and then only re-solved with new data: no rebuild per instant.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import clarabel
import numpy as np

from planner.model.robot import Hexapod
from planner.model.stance import Stance
from planner.model.stiffness import wrench_maps


def equilibrium_matrix(toes: np.ndarray, com: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """The map from the local forces of n toes (n, 3) at ``toes`` (n, 3) [m], in their contact
    ``frames`` (n, 3, 3), to the wrench about ``com`` (eq. 3-5: G_k = [I; P_k], applied to C_k^T y_k),
    (6, 3n)."""
    wrench = wrench_maps(np.asarray(toes) - com)
    return (wrench @ frames.transpose(0, 2, 1)).transpose(1, 0, 2).reshape(6, 3 * len(toes))


@dataclass(frozen=True, eq=False)
class StanceMatrices:
    """A stance's constraint data for its n stance legs, in local contact coordinates.

    Attributes:
        legs: indices of the stance legs, (n,).
        frames: contact frames C_i of the stance toes, (n, 3, 3).
        jacobians: world-frame Jacobians J_i of the stance legs, (n, 3, 3) [m/rad].
        equilibrium: the map y -> wrench about the COM, (6, 3n).
        torque_blocks: J_i^T C_i^T, mapping y_i -> tau_i, (n, 3, 3) [m].
        load: external wrench about the COM, (6,) [N, N m].
        friction: mu_i of each stance toe, (n,).
    """

    legs: np.ndarray
    frames: np.ndarray
    jacobians: np.ndarray
    equilibrium: np.ndarray
    torque_blocks: np.ndarray
    load: np.ndarray
    friction: np.ndarray

    @classmethod
    def of(cls, hexapod: Hexapod, stance: Stance) -> StanceMatrices:
        """The matrices of ``stance`` for ``hexapod``, computed once per stance and robot."""
        return stance.derived((cls, hexapod), lambda: cls._compute(hexapod, stance))

    @classmethod
    def _compute(cls, hexapod: Hexapod, stance: Stance) -> StanceMatrices:
        legs = stance.legs
        frames = stance.frames[legs]
        world_from_local = frames.transpose(0, 2, 1)  # C_k^T
        equilibrium = equilibrium_matrix(stance.toes[legs], stance.com, frames)
        # The stance is validated already: skip the public method's checks on this hot path.
        jac = stance.rotation_body_to_world @ hexapod.leg_jacobians(legs, stance.joint_angles[legs])
        torque_blocks = jac.transpose(0, 2, 1) @ world_from_local
        return cls(legs, frames, jac, equilibrium, torque_blocks, stance.external_wrench(hexapod),
                   stance.mu[legs])

    def to_world(self, local: np.ndarray) -> np.ndarray:
        """Local forces (n, 3) -> world forces (6, 3) with zeros for lifted legs [N]."""
        forces = np.zeros((6, 3))
        forces[self.legs] = (self.frames.transpose(0, 2, 1) @ local[:, :, None])[..., 0]
        return forces

    def to_local(self, forces: np.ndarray) -> np.ndarray:
        """World forces (6, 3) -> local forces of the stance legs (n, 3) [N]."""
        return (self.frames @ forces[self.legs][:, :, None])[..., 0]

    def torques(self, local: np.ndarray) -> np.ndarray:
        """Joint torques tau_i = J_i^T f_i of the stance legs from local forces, (n, 3) [N m]."""
        return (self.torque_blocks @ local[:, :, None])[..., 0]


@dataclass(frozen=True)
class ForceBox:
    """Optional bounds on each stance toe's force in its contact frame: ``f_n <= max_normal`` and
    ``|f_t1|, |f_t2| <= max_tangent`` [N] (``inf``: no bound). Not the paper's: they keep forces
    within what a command interface (an action space) can express."""

    max_normal: float = math.inf
    max_tangent: float = math.inf

    def rows(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One inequality row per bound for n toes: the force column (k,), its sign (k,) and the
        bound (k,) [N]; normals first (n rows), then +-f_t1, +-f_t2 (4n rows), each group only
        when its bound is finite. Read-only arrays, built once per box and n (the safety filter
        asks for them at every step)."""
        return _box_rows(self.max_normal, self.max_tangent, n)


@functools.lru_cache(maxsize=64)
def _box_rows(max_normal: float, max_tangent: float, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:meth:`ForceBox.rows` of the box ``(max_normal, max_tangent)``."""
    columns, signs, bounds = [], [], []
    if math.isfinite(max_normal):
        columns.append(3 * np.arange(n))
        signs.append(np.ones(n))
        bounds.append(np.full(n, max_normal))
    if math.isfinite(max_tangent):
        columns.append(np.repeat(3 * np.arange(n)[:, None] + [1, 2], 2, axis=1).ravel())
        signs.append(np.tile([1.0, -1.0], 2 * n))
        bounds.append(np.full(4 * n, max_tangent))
    rows = ((np.concatenate(columns), np.concatenate(signs), np.concatenate(bounds)) if columns
            else (np.zeros(0, dtype=int), np.zeros(0), np.zeros(0)))
    for array in rows:
        array.setflags(write=False)
    return rows


class ContactRows:
    """Row and column layout of a contact SOCP with n stance toes, shared by every problem here.

    Columns: the 3n local forces y, then ``extra_cols`` problem-specific scalars (S_tau_inv, a
    slack). Rows, in Clarabel's cone order: equilibrium (zero cone, 6), torque upper and lower
    bounds (3n each), minimum normal force (n), ``extra_rows`` problem-specific inequalities
    (all nonnegative cone), then one 3-row second-order cone per toe ``(c_i f_n, f_t1, f_t2)``,
    and with ``offset_cones`` a second one per toe ``(c'_i f_n - d_i, f_t1, f_t2)``
    (:meth:`fill_offset_cones`).
    """

    def __init__(self, n: int, extra_cols: int = 0, extra_rows: int = 0, offset_cones: bool = False) -> None:
        self.n, self.nx = n, 3 * n + extra_cols
        self.equilibrium = slice(0, 6)
        self.torque_upper = slice(6, 6 + 3 * n)
        self.torque_lower = slice(6 + 3 * n, 6 + 6 * n)
        self.torques = slice(6, 6 + 6 * n)
        self.normal = np.arange(6 + 6 * n, 6 + 7 * n)
        self.extra = np.arange(6 + 7 * n, 6 + 7 * n + extra_rows)
        self.cone = np.arange(6 + 7 * n + extra_rows, 6 + 10 * n + extra_rows)
        end = 6 + 10 * n + extra_rows
        self.offset_cone = np.arange(end, end + (3 * n if offset_cones else 0))
        self.m = end + len(self.offset_cone)
        self.extra_cols = np.arange(3 * n, self.nx)
        k, r, c = np.meshgrid(np.arange(n), np.arange(3), np.arange(3), indexing="ij")
        self._block_rows, self._block_cols = (3 * k + r).ravel(), (3 * k + c).ravel()
        # the rows' index arrays, built once: fill() runs at every safety-filter and force-planner call
        self._upper_blocks, self._lower_blocks = 6 + self._block_rows, 6 + 3 * n + self._block_rows
        self._normal_columns, self._force_columns = 3 * np.arange(n), np.arange(3 * n)

    def cones(self) -> list:
        nonnegative = 7 * self.n + len(self.extra)
        n_cones = self.n + len(self.offset_cone) // 3
        return [clarabel.ZeroConeT(6), clarabel.NonnegativeConeT(nonnegative)] + [
            clarabel.SecondOrderConeT(3) for _ in range(n_cones)]

    def pattern(self) -> np.ndarray:
        """Structural non-zeros of the force columns, (m, nx); callers add their extra entries."""
        n = self.n
        pattern = np.zeros((self.m, self.nx), dtype=bool)
        pattern[self.equilibrium, :3 * n] = True
        pattern[self._upper_blocks, self._block_cols] = True
        pattern[self._lower_blocks, self._block_cols] = True
        pattern[self.normal, self._normal_columns] = True
        pattern[self.cone, self._force_columns] = True
        pattern[self.offset_cone, np.arange(len(self.offset_cone))] = True
        return pattern

    def fill(self, mats: StanceMatrices, cone_slope: np.ndarray, torque_limit: float,
             min_normal_force: float, force_unit: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """Dense A and b of the shared rows: ``cone_slope`` (n,) is mu_i / S_mu.

        ``force_unit`` [N] is the unit of the force variables (e.g. the robot's weight): the
        load, the torque limit [N m] and the minimum normal force [N] are expressed in it.
        """
        n = self.n
        a = np.zeros((self.m, self.nx))
        b = np.zeros(self.m)
        a[self.equilibrium, :3 * n] = mats.equilibrium
        b[self.equilibrium] = -mats.load / force_unit
        blocks = mats.torque_blocks.ravel()
        a[self._upper_blocks, self._block_cols] = blocks
        a[self._lower_blocks, self._block_cols] = -blocks
        b[self.torques] = torque_limit / force_unit
        a[self.normal, self._normal_columns] = -1.0
        b[self.normal] = -min_normal_force / force_unit
        scale = np.ones(3 * n)
        scale[0::3] = cone_slope
        a[self.cone, self._force_columns] = -scale
        return a, b

    def fill_offset_cones(self, a: np.ndarray, b: np.ndarray, slope: np.ndarray, offset: np.ndarray) -> None:
        """Writes the second cones into ``a`` and ``b``: ``||(f_t1, f_t2)|| <= slope_i f_n - offset_i``
        for each toe (``slope``, ``offset`` (n,), the offset in the force unit of :meth:`fill`)."""
        scale = np.ones(3 * self.n)
        scale[0::3] = slope
        a[self.offset_cone, np.arange(3 * self.n)] = -scale
        b[self.offset_cone] = 0.0
        b[self.offset_cone[0::3]] = -np.asarray(offset, dtype=float)
