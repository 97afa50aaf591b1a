"""Studies on top of the environment, run from the command line (``python -m climb_env``): the
expert against the plan (compare-plan), the planner's feasibility labels in simulation
(validate-feasibility), and the expert's episode as a GIF (demo)."""

from climb_env.studies.compare_plan import (
    agreement,
    agreement_report,
    plot_against_plan,
    simulate_against_plan,
)
from climb_env.studies.demo import play_expert, save_gif
from climb_env.studies.episode import Climb, expert_climb, play
from climb_env.studies.feasibility_check import (
    SimulatedPoint,
    feasibility_summary,
    sample_points,
    validate_feasibility,
)

__all__ = [
    "Climb", "SimulatedPoint", "agreement", "agreement_report", "expert_climb", "feasibility_summary",
    "play", "play_expert", "plot_against_plan", "sample_points", "save_gif", "simulate_against_plan",
    "validate_feasibility",
]
