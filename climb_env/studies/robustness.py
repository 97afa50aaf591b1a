"""The robustness study: seeded episodes of the built-in scenarios for two agents the planner's
margin should carry.

* ``privileged-expert`` under randomisation (:data:`RANDOMIZATION`: mu, payload, servo stiffness, wall gap
  drawn per seed), knowing the drawn mu, payload and servo gains (``expert_knowledge="privileged"``,
  the best case); for each draw the study also asks the force planner whether the plan's postures are
  feasible at that mu and payload (S_mu = 1.8): a draw the planner rejects is reported but is not
  the expert's to climb.
* ``nominal-expert``: the same episodes, the expert knowing only the nominal mu, payload and gains.
* ``random-in-filter``: uniformly random actions inside :class:`~climb_env.SafetyFilter` at S_mu =
  1.8 on the nominal scenario, each seed a different stream of proposals: whatever a policy
  proposes, does the robot stay on the walls?

``python -m climb_env robustness`` runs it over local processes or Ray with a progress bar and
writes a table (per scenario and agent) and every episode as JSON.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from climb_env.env import Randomization, TwoWallClimbEnv
from climb_env.plan_store import shipped_plan
from climb_env.safety_filter import SafetyFilter
from climb_env.studies.episode import play
from planner import DEFAULT_S_MU, Backend, parallel_map, replan_forces

RANDOMIZATION = Randomization()
"""The randomisation of the study: the environment's default ranges (mu 0.6-1.2, payload 0-3 kg,
servo stiffness ±20 %, wall gap ±1 cm)."""
AGENTS = ("privileged-expert", "nominal-expert", "random-in-filter", "estimated-expert", "payload-expert")
"""Every agent the study can run: the expert with each :data:`climb_env.KNOWLEDGE` but none's own
(``"<knowledge>-expert"``), and the random agent inside the safety filter."""
DEFAULT_AGENTS = AGENTS[:3]
"""The agents a study runs unless told: the README's table."""


@dataclass(frozen=True)
class RobustEpisode:
    """One seeded episode.

    Attributes:
        scenario, agent, seed: which episode.
        mu, payload, stiffness_scale, wall_gap: what the reset drew (None: nominal).
        feasible: whether the force planner finds the plan's forces at the drawn mu and payload
            (always True without randomisation).
        outcome: ``"climbs"``, ``"slips"`` or ``"falls"``; reason: the termination reason.
        min_s_mu: least measured S_mu of the loaded stance toes; max_slip: largest loaded-toe slip [m].
        interventions: steps on which the filter changed the proposal (the random agent).
        steps, seconds: the episode's length [control steps] and wall time [s].
    """

    scenario: str
    agent: str
    seed: int
    mu: float | None
    payload: float | None
    stiffness_scale: float | None
    wall_gap: float | None
    feasible: bool
    outcome: str
    reason: str
    min_s_mu: float
    max_slip: float
    interventions: int
    steps: int
    seconds: float


def _episode(task: tuple) -> RobustEpisode:
    scenario, agent, seed, s_mu, filter_options, env_options = task
    if agent.endswith("-expert"):
        knowledge = agent.removesuffix("-expert")
        env = TwoWallClimbEnv(scenario, randomize=RANDOMIZATION, expert_knowledge=knowledge, **env_options)
        act = lambda _: env.expert_action()  # noqa: E731
        wrapped = env
    elif agent == "random-in-filter":
        env = TwoWallClimbEnv(scenario, **env_options)
        wrapped = SafetyFilter(env, s_mu=s_mu, **filter_options)
        rng = np.random.default_rng([0, seed])  # the proposals of agents.RandomAgent(seed=0)
        act = lambda _: rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32)  # noqa: E731
    else:
        raise ValueError(f"agent must be one of {AGENTS}, got {agent!r}")
    try:
        climb = play(wrapped, act, seed)
        drawn = env.drawn
    finally:
        wrapped.close()
    feasible = True
    if drawn["mu"] is not None or drawn["payload"] is not None:
        plan = env.plan
        terrain = plan.terrain if drawn["mu"] is None else plan.terrain.with_mu(drawn["mu"])
        feasible = replan_forces(plan, terrain, payload=drawn["payload"] or 0.0).found
    return RobustEpisode(scenario, agent, seed, drawn["mu"], drawn["payload"], drawn["stiffness_scale"],
                         drawn["wall_gap"], feasible, climb.outcome, climb.reason, climb.min_s_mu,
                         climb.max_slip, climb.interventions, climb.steps, climb.seconds)


@dataclass(frozen=True)
class RobustnessStudy:
    """Every episode of a run, with a table of them."""

    episodes: tuple[RobustEpisode, ...]
    s_mu: float
    filter_options: dict = field(default_factory=dict)
    """The random agent's further :class:`~climb_env.SafetyFilter` keywords (its rate bound, its floor)."""
    env_options: dict = field(default_factory=dict)
    """Further environment keywords of every episode (``replan``)."""

    def table(self) -> str:
        """Markdown: per scenario and agent, the episodes, the feasible draws, how many of those
        climbed, slipped and fell, and the least measured S_mu over them."""
        rows = ["| scenario | agent | episodes | feasible draws | climbs | slips | falls | least S_mu "
                "| largest slip [mm] | filter interventions per step |", "|---" * 10 + "|"]
        keys = dict.fromkeys((e.scenario, e.agent) for e in self.episodes)
        for scenario, agent in keys:
            group = [e for e in self.episodes if (e.scenario, e.agent) == (scenario, agent)]
            feasible = [e for e in group if e.feasible]
            count = {o: sum(e.outcome == o for e in feasible) for o in ("climbs", "slips", "falls")}
            least = min((e.min_s_mu for e in feasible if not math.isnan(e.min_s_mu)), default=math.nan)
            slip = max((e.max_slip for e in feasible), default=math.nan)
            per_step = (sum(e.interventions for e in group) / max(1, sum(e.steps for e in group))
                        if agent == "random-in-filter" else math.nan)
            rows.append(f"| {scenario} | {agent} | {len(group)} | {len(feasible)} | {count['climbs']} | "
                        f"{count['slips']} | {count['falls']} | {least:.2f} | {1e3 * slip:.1f} | "
                        + ("-" if math.isnan(per_step) else f"{per_step:.2f}") + " |")
        failed = [e for e in self.episodes if e.feasible and e.outcome != "climbs"]
        lines = [f"- {e.scenario}, {e.agent}, seed {e.seed}: {e.outcome} ({e.reason})" for e in failed]
        return "\n".join(rows + ([""] + lines if lines else []))

    def save(self, folder: str | Path) -> Path:
        """Write ``robustness.json`` and ``robustness.md`` into ``folder``; returns the folder."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        data = {"s_mu": self.s_mu, "filter_options": self.filter_options, "env_options": self.env_options,
                "randomization": asdict(RANDOMIZATION),
                "episodes": [asdict(e) for e in self.episodes]}
        (folder / "robustness.json").write_text(json.dumps(data, indent=1))
        (folder / "robustness.md").write_text(self.table() + "\n")
        return folder


def robustness_study(scenarios: Sequence[str], seeds: int = 20, agents: Sequence[str] = DEFAULT_AGENTS,
                     s_mu: float = DEFAULT_S_MU, processes: int | None = None,
                     progress: bool = True, backend: Backend | None = None,
                     filter_options: dict | None = None, env_options: dict | None = None) -> RobustnessStudy:
    """Run ``seeds`` episodes (reset seeds 0 .. seeds-1) of each agent on each built-in scenario,
    over ``backend`` (default: local processes, ``processes`` of them); ``filter_options`` are
    further keywords of the random agent's :class:`~climb_env.SafetyFilter` (``max_force_change``,
    ``loaded_min_normal_force``),
    ``env_options`` of every episode's environment (``replan``)."""
    for scenario in scenarios:
        shipped_plan(scenario)  # an unknown name fails here, not in a worker
    unknown = sorted(set(agents) - set(AGENTS))
    if unknown:
        raise ValueError(f"unknown agents {unknown}; choose among {AGENTS}")
    env_options = {k: v for k, v in (env_options or {}).items() if v is not None}
    tasks = [(scenario, agent, seed, s_mu, dict(filter_options or {}), env_options) for scenario in scenarios
             for agent in agents for seed in range(seeds)]
    # each worker runs at most 8 episodes: PyBullet worlds leak a little
    results = parallel_map(_episode, tasks, backend or Backend(processes=processes), max_tasks_per_worker=8)
    episodes = list(tqdm(results, total=len(tasks), desc="episodes", disable=not progress))
    return RobustnessStudy(tuple(episodes), s_mu, dict(filter_options or {}), env_options)
