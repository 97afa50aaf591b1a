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
from climb_env.studies.feasibility_check import (
    SimulatedPoint,
    feasibility_summary,
    run_expert,
    sample_points,
    validate_feasibility,
)

__all__ = [
    "SimulatedPoint", "agreement", "agreement_report", "feasibility_summary", "play_expert",
    "plot_against_plan", "run_expert", "sample_points", "save_gif", "simulate_against_plan",
    "validate_feasibility",
]
