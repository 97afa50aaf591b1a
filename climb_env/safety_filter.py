"""SafetyFilter: projects every proposed action onto the planner's safe force set before it acts.

An action of ``TwoWallClimb-v0`` is the desired contact force at each toe. At every step the
filter reads the measured stance, turns the proposed action into world forces, and replaces them
by the nearest forces (least squares, :class:`planner.ForceProjector`) that

* balance the robot's weight (equilibrium, eq. 3-6 of the paper),
* lie in the friction cone shrunk by ``s_mu``: ``||f_t|| <= (mu / s_mu) f_n``,
* keep every joint torque within ``tau_max / s_tau``,
* push each stance toe with at least ``loaded_min_normal_force`` where such forces are safe (the
  expert's floor, ``expert_min_normal_force``: 20 N by default), else ``min_normal_force``. A toe
  commanded 2 N carries nothing once realised: a random agent's proposals projected onto the 2 N
  floor left a toe at 0 N on the angled walls, and loaded again it slid 2 cm (measured S_mu 1.00;
  1.59 with the 20 N floor),
* with ``max_force_change``, stay within it of the forces the toes exert now (measured),
  componentwise in each contact frame: a rate bound on what one control step asks for (dropped,
  and reported, where it and the safe set do not meet),
* and, with ``realisation_error``, keep ``realised_s_mu`` (1.3) for every force within that radius
  of the command (:meth:`planner.ForceProjector.project`): a margin for what the robot realises.
  ``"measured"`` takes the radius from the execution itself, the largest distance between a
  loaded stance toe's measured and commanded force over the last second
  (:meth:`~climb_env.env.TwoWallClimbEnv.realisation_errors`). That distance does not grow with
  how far a step moves the command (random proposals inside the filter, obstacle: a median of
  2.1 N for steps moving a toe's command by under 5 N and 2.2 N for over 80 N; 99 % of steps
  under 6 N), so the guarantee for what the robot realises is a margin around each command, not
  a rate bound. ``"transient"`` takes it from the part of that error that changes from one step to
  the next (the largest change of a toe's error vector over the last second): under
  randomisation with the nominal model (payload, servo gains, gap drawn) the error is mostly a
  persistent model error of 12 N and more, "measured" makes the radius 40-100 N and its forces
  then cost climbs, while what a step's execution adds to it stays at 9-16 N (the comparison's
  seed 1). The persistent part is what the gap between ``s_mu`` and ``realised_s_mu`` covers.
  Dropped, and reported, where the margin and the safe set do not meet. Off by default: under
  randomisation PPO trained from scratch inside the filter fell in 8 of 161 training episodes
  with "transient" (6 of them the body sinking below its plan, not a slip), 1 of 157 without
  (docs/ARCHITECTURE.md, Executed safety). With the payload weighed (``expert_knowledge=
  "estimated"``) and the servos' gains identified (``estimate_servo_gains``), a fixed radius of
  8 N at ``realised_s_mu=1.8`` trained PPO and SAC in the residual mode and PPO in the internal
  mode without a fall on the steps plan's two rounds (``agents.PRESETS["randomized-estimated"]``)
  and PPO on the obstacle's first six rounds and the angled walls' whole climb, and a random agent
  inside it climbs all 80 whole randomised climbs of the built-ins (without the servos identified
  it fell on 10 of 78 draws, most on the obstacle under servos softer than modelled).

What the filter guarantees is the commanded forces, and, as far as the execution misses them by
no more than the radius, ``realised_s_mu`` for the realised ones; the environment realises them
(measured footholds, the legs' weight held, the body's acceleration in the load:
docs/ARCHITECTURE.md, Executed safety), which is what makes the measured margin follow the
commanded one.

When that set is empty it applies the forces with the most margin (the least common violation of
the bounds) and reports ``info["filter_feasible"] = False``. It never raises during an episode: if
the stance cannot be read or the solver fails, the action passes through unchanged, with
``filter_feasible = False`` and the reason in ``info["filter_reason"]`` (also logged).

Keys added to ``info`` at every step:

====================== =====================================================================
``filter_correction``  ``||f_applied - f_proposed||`` over the stance toes (Frobenius) [N]
``filter_feasible``    whether the applied forces satisfy every bound
``filter_reason``      why not (empty when feasible)
``filter_s_mu``        friction safety factor of the applied forces, as planned (not measured)
``filter_s_tau``       torque safety factor of the applied forces, as planned
``filter_time``        wall time of the filter on this step [s]
``filter_intervened``  whether the filter changed the proposal (by more than ``INTERVENTION`` N)
``filter_interventions`` how many steps of this episode it changed
``filter_rate_bound_met`` whether the applied forces are within the rate bound (True without one)
``filter_min_normal_force`` the floor the applied forces keep: the loaded one, or the lower [N]
``filter_realisation_error`` the realisation margin's radius on this step [N] (0 without one)
``filter_realisation_bound_met`` whether the applied forces keep it (True without one)
====================== =====================================================================

The safe forces must also fit the action's force range, so the projection includes it as a box
on each toe's force (the environment's :class:`~climb_env.env.ActionMapping`, from its settings
``normal_force_range`` and ``tangent_force_max``): the result is the nearest safe action, never a
safe force set clipped afterwards (which would no longer balance the load). A lifted leg's action
entries are ignored by the environment; the filter leaves them as proposed. The stance is the one
``measured_stance()`` reports, with the stance mask the action will be applied with.
"""

from __future__ import annotations

import collections
import logging
import math
import numbers
import time
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from climb_env.errors import InvalidActionError, InvalidValueError
from planner import DEFAULT_MIN_NORMAL_FORCE, DEFAULT_S_MU, ForceProjector, ProjectionResult

logger = logging.getLogger(__name__)

INTERVENTION = 0.5
"""A correction above this counts as an intervention [N] (below it: the float32 round trip of an
action that was safe already)."""
REALISATION_WINDOW = 1.0
"""How far back the measured realisation error reaches [s]."""
REALISATION_MODES = ("measured", "transient")
"""The ``realisation_error`` values that read the radius from the execution."""


def is_realisation_error(value: Any) -> bool:
    """Whether :class:`SafetyFilter` takes ``value`` as its ``realisation_error``: None, a finite
    force >= 0 [N] or one of :data:`REALISATION_MODES`."""
    if value is None or (isinstance(value, str) and value in REALISATION_MODES):
        return True
    return (isinstance(value, numbers.Real) and not isinstance(value, bool)
            and math.isfinite(value) and value >= 0)


class SafetyFilter(gym.ActionWrapper):
    """Projects each proposed action of a ``TwoWallClimb-v0`` environment onto the safe force set.

    Args:
        env: the environment (or a wrapper around it); its ``unwrapped`` must provide
            ``measured_stance()``, ``action_to_forces(action)``, ``forces_to_action(forces)``,
            ``action_mapping`` and ``hexapod``.
        s_mu: friction safety factor the cone is shrunk by (>= 1; the paper uses 1.8).
        s_tau: torque safety factor, joint torques within ``tau_max / s_tau`` (>= 1).
        min_normal_force: least normal force at each stance toe [N] (>= 0).
        loaded_min_normal_force: least normal force at each stance toe where such forces are safe
            [N] (None: the environment's ``expert_min_normal_force``, 20 N by default; where none
            are, ``min_normal_force`` holds; at or below ``min_normal_force``: that one floor).
        max_force_change: the rate bound [N per force component per control step] (None: none).
        realisation_error: the realisation margin's radius: None (the default: none), a force [N],
            ``"measured"`` (the largest realisation error of the last second, read from the
            environment at each :meth:`action`) or ``"transient"`` (the largest step-to-step change
            of a loaded toe's realisation error vector over the last second).
        realised_s_mu: the friction safety factor every force within that radius of the command keeps
            (>= 1; 1: the cone itself, no slip).
        solver: how the projection is solved, one of :data:`planner.PROJECTION_SOLVERS` (None: the
            environment's ``projection_solver``, ``"clarabel"`` by default; ``"generated"``: a QOCO
            solver generated and compiled for it on first use, Clarabel where it cannot be built).
    """

    def __init__(self, env: gym.Env, s_mu: float = DEFAULT_S_MU, s_tau: float = 1.0,
                 min_normal_force: float = DEFAULT_MIN_NORMAL_FORCE,
                 max_force_change: float | None = None,
                 loaded_min_normal_force: float | None = None,
                 realisation_error: float | str | None = None, realised_s_mu: float = 1.3,
                 solver: str | None = None) -> None:
        super().__init__(env)
        base = env.unwrapped
        if loaded_min_normal_force is None and hasattr(base, "settings"):
            loaded_min_normal_force = base.settings.expert_min_normal_force
        for name, value, low in (("s_mu", s_mu, 1.0), ("s_tau", s_tau, 1.0),
                                 ("min_normal_force", min_normal_force, 0.0),
                                 ("realised_s_mu", realised_s_mu, 1.0),
                                 ("loaded_min_normal_force", loaded_min_normal_force or 0.0, 0.0)):
            if not np.isfinite(value) or value < low:
                raise InvalidValueError(f"SafetyFilter {name}", value, f"be a number >= {low}")
        for method in ("measured_stance", "action_to_forces", "forces_to_action", "action_mapping",
                       "hexapod", "realisation_errors", "realisation_error_vectors"):
            if not hasattr(base, method):
                raise TypeError(f"SafetyFilter needs a TwoWallClimb environment; {type(base).__name__} "
                                f"has no '{method}'")
        self.s_mu = float(s_mu)
        self.s_tau = float(s_tau)
        self.min_normal_force = float(min_normal_force)
        mapping = base.action_mapping
        self._min_normal = max(self.min_normal_force, mapping.normal_force_range[0])
        self.loaded_min_normal_force = float(loaded_min_normal_force or 0.0)
        # the floors tried in turn: the loaded one where it is feasible, then the plain one
        self._floors = tuple(dict.fromkeys((min(max(self.loaded_min_normal_force, self._min_normal),
                                                mapping.normal_force_range[1]), self._min_normal)))
        self._max_normal, self._max_tangent = mapping.normal_force_range[1], mapping.tangent_force_max
        self.max_force_change = (float(max_force_change) if max_force_change is not None
                                 else math.inf)
        if not self.max_force_change > 0:
            raise InvalidValueError("SafetyFilter max_force_change", max_force_change,
                                    "be a positive force [N] per control step (None: no rate bound)")
        if not is_realisation_error(realisation_error):
            raise InvalidValueError("SafetyFilter realisation_error", realisation_error,
                                    "be None, a force >= 0 [N], 'measured' or 'transient'")
        self.measured_realisation = isinstance(realisation_error, str)
        if not self.measured_realisation:
            self._fixed_realisation = 0.0 if realisation_error is None else float(realisation_error)
        self.realisation_error = realisation_error
        self.realised_s_mu = float(realised_s_mu)
        hz = base.settings.control_hz if hasattr(base, "settings") else 30.0
        # the largest realisation error of each of the last steps
        window = max(1, round(REALISATION_WINDOW * hz))
        self._realised: collections.deque[float] = collections.deque(maxlen=window)
        self._last_error_vectors: np.ndarray | None = None  # "transient": the last read error vectors
        if solver is None:
            solver = base.settings.projection_solver if hasattr(base, "settings") else "clarabel"
        self.projector = ForceProjector(base.hexapod, solver)
        self._report: dict[str, Any] = {}
        self._interventions = 0
        self._low = self.action_space.low
        self._high = self.action_space.high

    def action(self, action) -> np.ndarray:
        """The safe action closest to ``action`` at the current measured stance (in the environment's
        ``action_mode``: the projection is of the forces the action asks for).

        Raises :class:`~climb_env.errors.InvalidActionError` (a ``ValueError``) only for a
        malformed action (wrong shape, NaN); any failure of the
        stance readout or the solver passes the action through and is reported in ``info``.
        """
        start = time.perf_counter()
        proposed = np.asarray(action, dtype=np.float32)
        if proposed.shape != self.action_space.shape:
            raise InvalidActionError(f"SafetyFilter: action must have shape {self.action_space.shape}, "
                                     f"got {proposed.shape}", proposed.shape)
        finite = np.isfinite(proposed)
        if not finite.all():
            raise InvalidActionError("SafetyFilter: the proposed action contains NaN or inf; the filter "
                                     "projects forces, it cannot repair a broken policy output",
                                     proposed.shape, tuple(np.flatnonzero(~finite).tolist()))
        proposed = np.clip(proposed, self._low, self._high)
        base = self.env.unwrapped
        try:
            stance = base.measured_stance()
            forces = np.asarray(base.action_to_forces(proposed), dtype=float)
            reference = base.measured_contact_forces() if math.isfinite(self.max_force_change) else None
            if self.measured_realisation:  # the last step's misses (the same again if it has not moved)
                self._read_realisation(base)
            radius = self.realisation_radius
            # the floors in turn with the realisation margin; failing that, the first safe one without
            tried = []
            for floor in self._floors:
                result = self.projector.project(stance, forces, self.s_mu, self.s_tau, floor,
                                                self._max_normal, self._max_tangent, reference,
                                                self.max_force_change, radius, self.realised_s_mu)
                tried.append((floor, result))
                if result.feasible and result.realisation_bound_met:
                    break
            else:
                floor, result = next(((f, r) for f, r in tried if r.feasible), tried[-1])
            safe, applied, clipped = self._to_action(result, proposed, stance.in_stance)
        except Exception as error:  # noqa: BLE001 -- the filter must not end an episode
            reason = f"the filter passed the action through: {type(error).__name__}: {error}"
            logger.warning(reason)
            self._report = {"filter_correction": 0.0, "filter_feasible": False, "filter_reason": reason,
                            "filter_s_mu": float("nan"), "filter_s_tau": float("nan"),
                            "filter_time": time.perf_counter() - start, "filter_intervened": False,
                            "filter_interventions": self._interventions, "filter_rate_bound_met": False,
                            "filter_min_normal_force": float("nan"), "filter_realisation_error": float("nan"),
                            "filter_realisation_bound_met": False}
            return proposed
        reason = result.reason
        if clipped:  # only the least-violating forces of an infeasible stance can leave the box
            reason = ("the forces exceed the action's force range; they were clipped to it"
                      + (f"; {reason}" if reason else ""))
        correction = float(np.linalg.norm((applied - forces)[stance.in_stance]))
        feasible = bool(result.feasible and not clipped)
        intervened = correction > INTERVENTION
        self._interventions += intervened
        self._report = {"filter_correction": correction, "filter_feasible": feasible,
                        "filter_reason": reason, "filter_s_mu": result.s_mu, "filter_s_tau": result.s_tau,
                        "filter_time": time.perf_counter() - start, "filter_intervened": intervened,
                        "filter_interventions": self._interventions,
                        "filter_rate_bound_met": result.rate_bound_met, "filter_min_normal_force": floor,
                        "filter_realisation_error": radius,
                        "filter_realisation_bound_met": result.realisation_bound_met}
        return safe

    def _read_realisation(self, base) -> None:
        """Adds the last step's largest realisation error (or, "transient", its largest change since
        the step before, over the toes loaded in both) to the window."""
        if self.realisation_error == "measured":
            errors = base.realisation_errors()
        else:
            vectors = base.realisation_error_vectors()
            previous, self._last_error_vectors = self._last_error_vectors, vectors
            if previous is None:
                return
            errors = np.linalg.norm(vectors - previous, axis=1)  # NaN unless loaded in both
        if np.isfinite(errors).any():
            self._realised.append(float(np.nanmax(errors)))

    @property
    def realisation_radius(self) -> float:
        """The realisation margin's radius the last projection kept [N]: the fixed one, or the
        largest realisation error (or its change) measured over the last second (0 before the
        first)."""
        if not self.measured_realisation:
            return self._fixed_realisation
        return max(self._realised, default=0.0)

    def _to_action(self, result: ProjectionResult, proposed: np.ndarray,
                   in_stance: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """The projected forces in action units (lifted legs as proposed), the forces that action
        asks for (6, 3) [N], and whether the action's force range clipped them."""
        base = self.env.unwrapped
        if base.settings.action_mode == "forces":
            safe = np.asarray(base.forces_to_action(result.forces), dtype=np.float32)
            lifted = np.repeat(~in_stance, 3)
            safe[lifted] = proposed[lifted]
        else:  # these modes bound the forces, not the action: the safe forces are expressible
            safe = np.asarray(base.forces_to_action(result.forces, clip=False), dtype=np.float32)
        # forces_to_action clips to the action range: a safe force outside it comes back different.
        applied = base.action_to_forces(safe)
        clipped = float(np.abs(applied - result.forces)[in_stance].max()) > 1e-3
        return safe, applied, clipped

    def reset(self, **kwargs):
        self._interventions = 0
        self._realised.clear()
        self._last_error_vectors = None
        return self.env.reset(**kwargs)

    def step(self, action) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        observation, reward, terminated, truncated, info = self.env.step(self.action(action))
        info = dict(info)
        info.update(self._report)
        return observation, reward, terminated, truncated, info

    @property
    def last_report(self) -> dict[str, Any]:
        """The filter's ``info`` entries of the last step."""
        return dict(self._report)
