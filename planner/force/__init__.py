"""The contact-force problems (paper section IV-B): the rows they share, the force planner (one
SOCP per instant, with the safety factors S_mu and S_tau) and the safety projection (the nearest
safe forces to proposed ones), plus a readable cvxpy oracle of both."""

from planner.force.planner import DEFAULT_S_MU, ForcePlanner, ForceResult, ForceSettings
from planner.force.projection import (
    DEFAULT_MIN_NORMAL_FORCE,
    PROJECTION_SOLVERS,
    ForceProjector,
    ProjectionResult,
    project_forces,
)
from planner.force.rows import ContactRows, ForceBox, StanceMatrices, equilibrium_matrix

__all__ = [
    "DEFAULT_MIN_NORMAL_FORCE", "DEFAULT_S_MU", "PROJECTION_SOLVERS", "ContactRows", "ForceBox",
    "ForcePlanner",
    "ForceProjector", "ForceResult", "ForceSettings", "ProjectionResult", "StanceMatrices",
    "equilibrium_matrix", "project_forces",
]
