"""The one-leg gait between consecutive postures, as the force planner's critical instants.

Between posture ``j-1`` and posture ``j`` the robot moves one leg at a time and pushes its body up;
the force planner looks at 12 critical instants per round (paper IV-B): 6 with one leg lifted (5 in
stance) and 6 after a body push (6 in stance). Two orders, matching what the posture planner
guarantees kinematically (:mod:`planner.posture.formulation`):

* ``interleaved=False`` (the posture planner's default): every leg steps while the body stays at
  pose ``j-1``, then the body is pushed to pose ``j`` in six equal pushes. Each toe of round ``j``
  is in the workspace of bodies ``j-1`` and ``j``, so every instant is reachable.
* ``interleaved=True`` (the paper's gait, for plans made with ``interleaved=True``): lift a leg,
  place it, push the body a sixth of the way, lift the next leg, ...

Body poses between postures are linear in (com, rpy). Joint angles come from IK with the exact
rotation (constraint E); a lifted leg's angles are those at its lift-off point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.errors import InvalidInputError
from planner.legs import LEG_NAMES, N_LEGS
from planner.model.robot import Hexapod
from planner.model.rotation import rotation_matrix
from planner.model.stance import Stance
from planner.terrain.walls import Terrain

DEFAULT_LEG_ORDER = (0, 1, 2, 3, 4, 5)
"""Order in which the legs step within a round: LF, LM, LB, RF, RM, RB."""


@dataclass(frozen=True, eq=False)
class Instant:
    """One critical instant of the gait.

    Attributes:
        round: j, the round whose step this instant belongs to (1..M).
        kind: ``"lift"`` (leg ``leg`` in the air) or ``"push"`` (after a body push, all six down).
        leg: the leg lifted at a lift instant; at a push instant, the leg whose step it follows
            (interleaved) or the k-th leg of the order (all steps, then all pushes).
        com: body centre of mass, (3,) [m].
        rpy: body roll, pitch, yaw, (3,) [rad].
        toes: toe positions (the lifted one at its lift-off point), (6, 3) [m].
        in_stance: which legs touch the walls, (6,) bool.
        regions: the contact region of each toe, 6 names.
    """

    round: int
    kind: str
    leg: int
    com: np.ndarray
    rpy: np.ndarray
    toes: np.ndarray
    in_stance: np.ndarray
    regions: tuple[str, ...]

    @property
    def label(self) -> str:
        what = f"{LEG_NAMES[self.leg]} lifted" if self.kind == "lift" else f"push after {LEG_NAMES[self.leg]}"
        return f"round {self.round}, {what}"

    def stance(self, hexapod: Hexapod, terrain: Terrain, payload: float = 0.0) -> Stance:
        """The stance of this instant: normals and mu from the regions, joint angles by IK.

        Raises :class:`~planner.errors.UnreachableError` when a toe cannot be reached.
        """
        regions = [terrain.region(name) for name in self.regions]
        normals = np.array([r.normal for r in regions])
        mu = np.array([r.mu for r in regions])
        return Stance.from_pose(hexapod, self.toes, normals, self.com, rotation_matrix(self.rpy),
                                in_stance=self.in_stance, mu=mu, payload=payload)


def gait_instants(com: np.ndarray, rpy: np.ndarray, toes: np.ndarray, regions, interleaved: bool = False,
                  leg_order=DEFAULT_LEG_ORDER) -> list[Instant]:
    """The 12 critical instants of every round of a posture plan.

    Args:
        com: COM per posture, start included, (M+1, 3) [m].
        rpy: roll, pitch, yaw per posture, (M+1, 3) [rad].
        toes: toe positions per posture, (M+1, 6, 3) [m].
        regions: region names per posture, M+1 tuples of 6.
        interleaved: the paper's lift-push-lift order instead of all steps then all pushes.
        leg_order: the order the six legs step in, a permutation of 0..5.
    """
    com, rpy, toes = (np.asarray(a, dtype=float) for a in (com, rpy, toes))
    rounds = len(com) - 1
    shapes_ok = rpy.shape == com.shape and toes.shape == (rounds + 1, N_LEGS, 3)
    if rounds < 1 or not shapes_ok or len(regions) != rounds + 1:
        raise InvalidInputError("a posture plan needs com (M+1, 3), rpy (M+1, 3), toes (M+1, 6, 3) and "
                                "M+1 region tuples, M >= 1")
    if sorted(leg_order) != list(range(N_LEGS)):
        raise InvalidInputError(f"leg_order must be a permutation of 0..5, got {leg_order}")
    instants = []
    for j in range(1, rounds + 1):
        def body(fraction: float, j: int = j) -> tuple[np.ndarray, np.ndarray]:
            return (com[j - 1] + fraction * (com[j] - com[j - 1]),
                    rpy[j - 1] + fraction * (rpy[j] - rpy[j - 1]))

        current, names = toes[j - 1].copy(), list(regions[j - 1])
        for k, leg in enumerate(leg_order):
            mask = np.ones(N_LEGS, dtype=bool)
            mask[leg] = False
            instants.append(Instant(j, "lift", leg, *body(k / N_LEGS if interleaved else 0.0),
                                    current.copy(), mask, tuple(names)))
            current[leg], names[leg] = toes[j, leg], regions[j][leg]
            if interleaved:
                instants.append(Instant(j, "push", leg, *body((k + 1) / N_LEGS), current.copy(),
                                        np.ones(N_LEGS, dtype=bool), tuple(names)))
        if not interleaved:  # every leg has stepped at pose j-1: now six pushes to pose j
            for k, leg in enumerate(leg_order):
                instants.append(Instant(j, "push", leg, *body((k + 1) / N_LEGS), current.copy(),
                                        np.ones(N_LEGS, dtype=bool), tuple(names)))
    return instants
