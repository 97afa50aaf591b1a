"""A stance: what the force planner, the safety factors and the projection need about one instant,
and the contact frames its forces are written in."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from planner.errors import InvalidInputError, checked_array
from planner.legs import N_LEGS
from planner.model.robot import Hexapod

_EYE3 = np.eye(3)


def contact_frames(normals: np.ndarray) -> np.ndarray:
    """Per-toe contact frames, shape (n, 3, 3): rows are (normal, tangent 1, tangent 2).

    Tangent 1 is horizontal along the wall (z x n), tangent 2 = n x t1 points up the wall, so a
    force's local coordinates are ``frames @ f = (f_n, f_t1, f_t2)``.
    """
    n = np.asarray(normals, dtype=float)
    # Cross products written out: np.cross costs more than the rest of a force solve here.
    t1 = np.zeros_like(n)
    t1[:, 0], t1[:, 1] = -n[:, 1], n[:, 0]
    norm = np.sqrt(t1[:, 0] ** 2 + t1[:, 1] ** 2)
    flat = norm < 1e-9  # a horizontal wall has no "along the wall": use x instead (x cross n)
    if flat.any():
        t1[flat] = np.stack([np.zeros(flat.sum()), -n[flat, 2], n[flat, 1]], axis=1)
        norm[flat] = np.linalg.norm(t1[flat], axis=1)
    t1 /= norm[:, None]
    t2 = np.empty_like(n)
    t2[:, 0] = n[:, 1] * t1[:, 2] - n[:, 2] * t1[:, 1]
    t2[:, 1] = n[:, 2] * t1[:, 0] - n[:, 0] * t1[:, 2]
    t2[:, 2] = n[:, 0] * t1[:, 1] - n[:, 1] * t1[:, 0]
    frames = np.empty((len(n), 3, 3))
    frames[:, 0], frames[:, 1], frames[:, 2] = n, t1, t2
    return frames


def unit_normals(normals: np.ndarray) -> np.ndarray:
    """Each row of ``normals`` (n, 3) scaled to unit length (a new array), as a :class:`Stance`
    holds them; :class:`InvalidInputError` for a zero row."""
    lengths = np.sqrt(np.einsum("ij,ij->i", normals, normals))
    if (lengths < 1e-9).any():
        raise InvalidInputError("Stance.normals has a zero row: give each toe its wall's normal")
    return normals / lengths[:, None]


@dataclass(frozen=True, eq=False)
class Stance:
    """The robot's contact state at one instant, in the world frame.

    Attributes:
        toes: toe positions, shape (6, 3) [m]; a lifted leg's row is ignored by the solvers.
        normals: inward unit wall normals at the toes (wall -> robot), shape (6, 3).
        joint_angles: joint angles of every leg, shape (6, 3) [rad].
        in_stance: which legs touch a wall, shape (6,) bool; at least three.
        mu: friction coefficient, a scalar or one per toe, shape (6,) (> 0).
        com: centre of mass, shape (3,) [m]; moments are taken about it.
        rotation_body_to_world: body orientation, shape (3, 3).
        payload: extra mass carried at the centre of mass [kg].
        acceleration: acceleration of the centre of mass, world frame, (3,) [m/s^2]; the forces then
            also provide ``m a`` (zero: the paper's quasi-static instant).
    """

    toes: np.ndarray
    normals: np.ndarray
    joint_angles: np.ndarray
    in_stance: np.ndarray = field(default_factory=lambda: np.ones(N_LEGS, dtype=bool))
    mu: np.ndarray | float = 1.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation_body_to_world: np.ndarray = field(default_factory=lambda: np.eye(3))
    payload: float = 0.0
    acceleration: np.ndarray | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "toes", checked_array(self.toes, (N_LEGS, 3), "Stance.toes", copy=True))
        set_(self, "normals", unit_normals(checked_array(self.normals, (N_LEGS, 3), "Stance.normals")))
        set_(self, "joint_angles",
             checked_array(self.joint_angles, (N_LEGS, 3), "Stance.joint_angles", copy=True))
        mask = np.asarray(self.in_stance)
        if mask.shape != (N_LEGS,):
            raise InvalidInputError(f"Stance.in_stance must have shape (6,), got {mask.shape}")
        mask = mask.astype(bool)
        legs = int(mask.sum())
        if legs < 3:
            raise InvalidInputError(
                f"Stance.in_stance has {legs} legs in stance; the robot needs at least 3 to brace")
        set_(self, "in_stance", mask)
        mu = np.asarray(self.mu, dtype=float)
        if mu.shape not in ((), (N_LEGS,)):
            raise InvalidInputError(f"Stance.mu must be a scalar or have shape (6,), got {mu.shape}")
        mu = np.full(N_LEGS, float(mu)) if mu.shape == () else mu.copy()
        if not (np.isfinite(mu).all() and (mu > 0).all()):
            raise InvalidInputError(f"Stance.mu must be positive (a friction coefficient), got {mu}; "
                                    "a wall without friction cannot hold the robot")
        set_(self, "mu", mu)
        set_(self, "com", checked_array(self.com, (3,), "Stance.com", copy=True))
        rotation = checked_array(self.rotation_body_to_world, (3, 3), "Stance.rotation_body_to_world",
                                 copy=True)
        if np.abs(rotation @ rotation.T - _EYE3).max() > 1e-6:
            raise InvalidInputError("Stance.rotation_body_to_world is not a rotation matrix")
        set_(self, "rotation_body_to_world", rotation)
        if not np.isfinite(self.payload) or self.payload < 0:
            raise InvalidInputError(f"Stance.payload must be a non-negative mass [kg], got {self.payload}")
        if self.acceleration is not None:
            set_(self, "acceleration",
                 checked_array(self.acceleration, (3,), "Stance.acceleration", copy=True))

    @classmethod
    def trusted(cls, toes: np.ndarray, normals: np.ndarray, joint_angles: np.ndarray,
                in_stance: np.ndarray, mu: np.ndarray, com: np.ndarray, rotation_body_to_world: np.ndarray,
                payload: float = 0.0, acceleration: np.ndarray | None = None,
                frames: np.ndarray | None = None) -> Stance:
        """A stance from arrays already in the form the checks give them (float arrays of the
        fields' shapes, finite; unit normals (:func:`unit_normals`); a bool mask of three legs or
        more; mu (6,) positive), neither checked nor copied: for data its caller has produced and
        checked, at every control step (the environment's measured stance: the checks and
        copies cost about 0.08 ms there, 30 numpy calls). ``frames``: the normals'
        :func:`contact_frames`, where the caller has them. The caller must not change the arrays
        afterwards."""
        stance = object.__new__(cls)
        stance.__dict__.update(toes=toes, normals=normals, joint_angles=joint_angles, in_stance=in_stance,
                               mu=mu, com=com, rotation_body_to_world=rotation_body_to_world, payload=payload,
                               acceleration=acceleration)
        if frames is not None:
            stance.__dict__["frames"] = frames  # the cached property's value
        return stance

    def derived(self, key, compute):
        """``compute()``, computed once per stance and ``key`` (a stance is frozen): what the force
        planner, the expert and the safety filter all derive from the same measured stance in one
        control step (:meth:`planner.force.rows.StanceMatrices.of`)."""
        cache = self.__dict__.setdefault("_derived", {})
        if key not in cache:
            cache[key] = compute()
        return cache[key]

    @property
    def legs(self) -> np.ndarray:
        """Indices of the legs in stance, shape (n,)."""
        return np.flatnonzero(self.in_stance)

    def toes_from_com(self) -> np.ndarray:
        """Toe positions relative to the centre of mass, the p_i of eq. 5, shape (6, 3) [m]."""
        return self.toes - self.com

    @cached_property
    def frames(self) -> np.ndarray:
        """Contact frames of all six toes, (6, 3, 3); see :func:`contact_frames`."""
        return contact_frames(self.normals)

    def external_wrench(self, hexapod: Hexapod) -> np.ndarray:
        """The external load on the body about the COM, [F_tot, M_tot] of eq. 3, shape (6,) [N, N m]:
        the weight of the robot and its payload, and the inertial load ``-m a`` of its
        acceleration."""
        weight = (hexapod.params.mass + self.payload) * hexapod.params.gravity
        if self.acceleration is None:
            return np.array([0.0, 0.0, -weight, 0.0, 0.0, 0.0])
        mass, (ax, ay, az) = hexapod.params.mass + self.payload, self.acceleration.tolist()
        return np.array([-mass * ax, -mass * ay, -weight - mass * az, 0.0, 0.0, 0.0])

    @classmethod
    def from_pose(cls, hexapod: Hexapod, toes, normals, com, rotation_body_to_world=None,
                  in_stance=None, mu=1.0, payload: float = 0.0) -> Stance:
        """Build a stance from toe positions and a body pose, solving IK (constraint E) per leg.

        Raises :class:`~planner.errors.UnreachableError` naming the leg that cannot reach.
        """
        rotation = np.eye(3) if rotation_body_to_world is None else np.asarray(rotation_body_to_world)
        toes = np.asarray(toes, dtype=float)
        com = np.asarray(com, dtype=float)
        if toes.shape != (N_LEGS, 3):
            raise InvalidInputError(f"toes must have shape (6, 3), got {toes.shape}")
        q = hexapod.inverse_kinematics_legs(toes - com, rotation)
        mask = np.ones(N_LEGS, dtype=bool) if in_stance is None else in_stance
        return cls(toes, normals, q, mask, mu, com, rotation, payload)
