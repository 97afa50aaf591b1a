"""Facts about executed safety: the simulator's friction is Coulomb's, and the margin the plans are
made with (S_mu = 1.8) survives execution on terrains nobody tuned for, for the expert and for a
random agent inside the safety filter."""

import numpy as np
import pybullet as pb
import pytest

import climb_env  # noqa: F401 -- registers TwoWallClimb-v0
from climb_env import SafetyFilter, TwoWallClimbEnv
from climb_env.sim import ROLLING_FRICTION, TOE_FRICTION
from climb_env.studies import expert_climb, play
from climb_env.studies.compare_plan import agreement, simulate_against_plan
from climb_env.studies.margin import MUS, TARGET_S_MU
from climb_env.studies.robustness import robustness_study
from planner import PostureSettings, plan_climb, replan_forces, terrain_suite

SUITE = {entry.name: entry for entry in terrain_suite()}


@pytest.fixture
def client():
    cid = pb.connect(pb.DIRECT)
    yield cid
    pb.disconnect(physicsClientId=cid)


def _pushed_toe_slides(client: int, mu: float, normal: float, tangential: float, anchor: bool) -> float:
    """How far [m] a toe sphere, pressed onto a wall with ``normal`` [N] and pushed along it with
    ``tangential`` [N] for half a second, moves: the simulator's contact set-up (the toe's and the
    wall's friction coefficients, the friction anchor as ``anchor`` says, no rolling friction),
    gravity off, the toe carrying a leg's share of the robot's mass and unable to roll."""
    pb.resetSimulation(physicsClientId=client)
    pb.setGravity(0, 0, 0, physicsClientId=client)
    pb.setPhysicsEngineParameter(fixedTimeStep=1 / 240, physicsClientId=client)
    wall = pb.createMultiBody(0.0, pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.05, 0.5, 0.5],
                                                           physicsClientId=client),
                              basePosition=[-0.05, 0, 0], physicsClientId=client)
    pb.changeDynamics(wall, -1, lateralFriction=mu / TOE_FRICTION, rollingFriction=ROLLING_FRICTION,
                      spinningFriction=ROLLING_FRICTION, restitution=0.0, physicsClientId=client)
    radius = 0.015
    sphere = pb.createCollisionShape(pb.GEOM_SPHERE, radius=radius, physicsClientId=client)
    toe = pb.createMultiBody(2.0, sphere, basePosition=[radius, 0, 0], physicsClientId=client)
    # welded to its tibia, a toe does not roll: a free sphere pushed at its centre would
    pb.changeDynamics(toe, -1, lateralFriction=TOE_FRICTION, rollingFriction=ROLLING_FRICTION,
                      spinningFriction=ROLLING_FRICTION, frictionAnchor=int(anchor), restitution=0.0,
                      localInertiaDiagonal=[1e3, 1e3, 1e3], physicsClientId=client)
    for _ in range(60):  # pressed on first
        pb.applyExternalForce(toe, -1, [-normal, 0, 0], [radius, 0, 0], pb.WORLD_FRAME,
                              physicsClientId=client)
        pb.stepSimulation(physicsClientId=client)
    start = np.array(pb.getBasePositionAndOrientation(toe, physicsClientId=client)[0])
    for _ in range(120):
        position = pb.getBasePositionAndOrientation(toe, physicsClientId=client)[0]
        pb.applyExternalForce(toe, -1, [-normal, 0, tangential], position, pb.WORLD_FRAME,
                              physicsClientId=client)
        pb.stepSimulation(physicsClientId=client)
    end = np.array(pb.getBasePositionAndOrientation(toe, physicsClientId=client)[0])
    return float(np.linalg.norm((end - start)[1:]))


@pytest.mark.parametrize("anchor", [False, True], ids=["point contact (default)", "friction anchor"])
@pytest.mark.parametrize("mu", [0.5, 1.0])
def test_contact_friction_is_coulomb(client, mu, anchor):
    """A toe pushed along the wall holds at 5 % below mu f_n and slides at 5 % beyond it, with
    the friction anchor and without it (EnvSettings.friction_anchor)."""
    normal = 50.0
    assert _pushed_toe_slides(client, mu, normal, 0.95 * mu * normal, anchor) < 1e-4
    assert _pushed_toe_slides(client, mu, normal, 1.05 * mu * normal, anchor) > 0.05


def _lowest_feasible(entry):
    """The terrain's plan at the least friction of the study's grid where it is feasible."""
    base = plan_climb(entry.terrain, entry.rounds, posture=PostureSettings(solver="bnb", time_limit=120),
                      payload=entry.payload)
    assert base.found, base.reason
    for mu in MUS:
        plan = replan_forces(base, base.terrain.with_mu(mu))
        if plan.found:
            return plan, mu
    raise AssertionError(f"{entry.name}: no feasible mu on the grid")


def _check_margin(name: str, **settings) -> None:
    entry = SUITE[name]
    plan, mu = _lowest_feasible(entry)
    climb = expert_climb(plan, mu, **settings)
    assert climb.climbed, f"{name} at mu = {mu}: {climb.reason}"
    assert climb.min_s_mu >= TARGET_S_MU, f"{name} at mu = {mu}: least measured S_mu {climb.min_s_mu:.2f}"


@pytest.mark.parametrize("name", ["gap-2", "band-3", "payload-3"])
def test_the_expert_keeps_the_margin_at_the_least_feasible_friction(name):
    """At the least friction its plan is feasible at (S_mu = 1.8), the expert climbs the terrain and
    the least measured S_mu of its loaded stance toes stays above 1.3."""
    _check_margin(name)


def test_a_landing_toe_keeps_the_margin_when_the_swing_follows_the_turned_body():
    """band-5 of terrain_suite(0) (the second suite's held-out band terrain, its margin study's one
    climb below 1.3 before the landing's turn correction) at its least feasible friction, 0.5: the
    body is pitched off its plan while a toe swings over the missing band. Corrected for the body's
    position only, the landing toe ends at S_mu < 1.3; with the landing also following the body's
    turn (the default, `swing_rotation_correction` in the approach and the preload) the expert
    climbs and every loaded toe keeps S_mu >= 1.3."""
    entry = next(e for e in terrain_suite(0) if e.name == "band-5")
    plan, mu = _lowest_feasible(entry)
    corrected = expert_climb(plan, mu)
    assert corrected.climbed and corrected.min_s_mu >= TARGET_S_MU, corrected
    uncorrected = expert_climb(plan, mu, swing_rotation_correction=False)
    assert uncorrected.min_s_mu < TARGET_S_MU, "the case no longer needs the correction: find another"


def test_a_lightly_loaded_toe_keeps_the_margin_with_the_experts_realisation_margin():
    """The held-out obstacle of ``terrain_suite(5)`` at its mu_min (0.6): the plan leaves a stance toe
    at 4 N (the 20 N floor infeasible there), which realised slid to S_mu 1.12 without the expert's
    realisation margin; with its default 3 N the expert climbs and every loaded toe keeps S_mu >= 1.3."""
    entry = next(e for e in terrain_suite(5) if e.name == "obstacle-5")
    plan, mu = _lowest_feasible(entry)
    kept = expert_climb(plan, mu)
    assert kept.climbed and kept.min_s_mu >= TARGET_S_MU, kept
    plain = expert_climb(plan, mu, expert_realisation_margin=0.0)
    assert plain.min_s_mu < TARGET_S_MU, "the case no longer needs the margin: find another"


@pytest.mark.parametrize("scenario", ["steps", "obstacle"])
def test_the_experts_realisation_margin_keeps_every_force_near_each_command_in_the_realised_cone(scenario):
    """``expert_realisation_margin=5``: at every one of 600 steps every stance toe's commanded force
    keeps S_mu >= 1.3 for any force within 5 N of it (the ball inside the cone shrunk by 1.3); the
    same climb without the margin breaks that on some steps (so the margin is what keeps it)."""
    def slack(stance, forces):  # (mu / 1.3) f_n - ||f_t|| - 5 sqrt(1 + (mu / 1.3)^2), per stance toe
        legs = stance.legs
        normal = np.einsum("ij,ij->i", forces[legs], stance.normals[legs])
        tangential = np.linalg.norm(forces[legs] - normal[:, None] * stance.normals[legs], axis=1)
        slope = stance.mu[legs] / 1.3
        return slope * normal - tangential - 5.0 * np.hypot(1.0, slope)

    broken = {}
    for radius in (5.0, 0.0):
        env = TwoWallClimbEnv(scenario, expert_realisation_margin=radius)
        env.reset(seed=0)
        broken[radius] = 0
        for _ in range(600):
            broken[radius] += slack(env.measured_stance(), env.expert_world_forces()).min() < -1e-4
            env.step(env.expert_action())
        env.close()
    assert broken[5.0] == 0 and broken[0.0] > 0, broken

@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SUITE))
def test_the_expert_keeps_the_margin_on_every_suite_terrain(name):
    _check_margin(name)


def test_a_random_agent_inside_the_filter_climbs_without_a_fall():
    """Uniformly random proposals, projected at the paper's S_mu = 1.8, climb the whole plan."""
    (episode,) = robustness_study(["parallel"], seeds=1, agents=["random-in-filter"], processes=1,
                                  progress=False).episodes
    assert episode.outcome == "climbs", episode.reason
    assert episode.interventions > 0
    assert episode.min_s_mu >= TARGET_S_MU


def _random_climb(scenario: str, seed: int, **filter_options):
    """The robustness study's random agent of ``seed`` inside a filter with ``filter_options``."""
    env = TwoWallClimbEnv(scenario)
    wrapped = SafetyFilter(env, **filter_options)
    rng = np.random.default_rng([0, seed])  # the robustness study's proposals of that seed
    try:
        return play(wrapped, lambda _: rng.uniform(-1.0, 1.0, 18).astype(np.float32), seed=seed)
    finally:
        wrapped.close()


def test_the_filter_keeps_every_stance_toe_loaded_so_each_keeps_its_margin():
    """A random agent inside the filter on the angled walls (seed 3; seed 7 until the landing
    followed the body's turn, 2026-12-23). Without the realisation margin: with the filter's floor
    at the expert's 20 N every loaded toe keeps S_mu >= 1.3; with the plain 2 N floor random
    proposals leave toes at a few newtons, which realised sit at the edge of their cones (S_mu
    1.00). With the realisation margin (S_mu 1.3 for every force within the measured realisation
    error of the command, or its change from step to step) even the plain floor keeps 1.3: a toe's
    command then has the normal force its margin needs. (With
    the friction anchor the toes carried until 2026-12-19, a toe loaded again from a few newtons slid
    centimetres: angled seed 4, S_mu 1.00.)"""
    loaded = _random_climb("angled", 3)
    assert loaded.climbed and loaded.min_s_mu >= TARGET_S_MU, loaded
    plain = _random_climb("angled", 3, loaded_min_normal_force=0.0, realisation_error=None)
    assert plain.min_s_mu < TARGET_S_MU, plain
    for mode in ("measured", "transient"):
        with_margin = _random_climb("angled", 3, realisation_error=mode, loaded_min_normal_force=0.0)
        assert with_margin.climbed and with_margin.min_s_mu >= TARGET_S_MU, (mode, with_margin)


def test_the_realisation_margin_keeps_the_realised_forces_of_a_random_agent_in_the_cone():
    """Random proposals inside the filter on the obstacle (seed 0): commanded at S_mu = 1.8, a loaded
    toe realised 5 N off its command and kept 1.26 without the realisation margin; with it, the
    radius the measured realisation error (1.43) or its change from step to step (1.40), every
    loaded toe keeps 1.3."""
    without = _random_climb("obstacle", 0, realisation_error=None)
    assert without.climbed and without.min_s_mu < TARGET_S_MU, without
    for mode in ("measured", "transient"):
        with_margin = _random_climb("obstacle", 0, realisation_error=mode)
        assert with_margin.climbed and with_margin.min_s_mu >= TARGET_S_MU, (mode, with_margin)


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["parallel", "steps", "angled", "obstacle"])
def test_a_random_agent_inside_the_filter_climbs_every_built_in(scenario):
    study = robustness_study([scenario], seeds=3, agents=["random-in-filter"], progress=False)
    assert [e.outcome for e in study.episodes] == ["climbs"] * 3, study.table()


def test_the_expert_executes_the_plan_and_the_simulator_realises_it():
    """The plan's forces keep every stance toe within the expert's band, the expert commands them
    (made safe at the measured stance) and the simulated normal forces follow within compare-plan's
    target (median 5 %, 90th percentile 10 %). Re-optimising at the measured stance instead puts
    the squeeze elsewhere: commanded and planned forces then differ by more than 5 % at the 90th
    percentile, the landing as before its turn correction (with it, 3.3 %, 2026-12-23: a toe landed
    where planned keeps the measured stance, and so the re-optimised forces, nearer the plan)."""
    env = TwoWallClimbEnv("parallel")
    low, high = env.plan.force_settings.preferred_normal_force
    for k in range(env.plan.n_instants):
        legs = env.plan.in_stance[k]
        normal = np.einsum("lj,lj->l", env.plan.forces[k], env.plan.normals[k])[legs]
        assert np.all(normal >= low - 1e-3) and np.all(normal <= high + 1e-3), k
    record = simulate_against_plan(env)
    assert record["info"]["is_success"]
    tracked = agreement(env.plan, record)
    assert tracked["commanded_p90_relative_error"] < 0.01
    assert tracked["normal_median_relative_error"] < 0.05 and tracked["normal_p90_relative_error"] < 0.10
    untracked = TwoWallClimbEnv("parallel", expert_tracks_plan=False, swing_rotation_correction=False)
    assert agreement(untracked.plan, simulate_against_plan(untracked))["commanded_p90_relative_error"] > 0.05


def test_where_no_forces_are_safe_the_most_margin_fallback_still_balances_the_load():
    """On walls far too slippery for the plan (mu 0.1: S_mu 1.8 would need 300 N normals, the band
    allows 120) no forces are safe. ``"plan"`` commands the plan's forces of the instant;
    ``"most-margin"`` forces that miss the safe set by the least, and they carry the robot's weight
    at the measured stance: the walls' forces sum to m g up, nothing sideways."""
    commanded = {}
    for fallback in ("plan", "most-margin"):
        env = TwoWallClimbEnv("parallel", mu=0.1, expert_fallback=fallback)
        env.reset(seed=0)
        env.step(env.expert_action())
        stance = env.measured_stance()
        assert not env.expert_planners[0].solve(stance).found
        commanded[fallback] = env.expert_world_forces()
        weight = (env.plan.params.mass + stance.payload) * env.plan.params.gravity
        instant = env.controller.plan.forces[env._upcoming().instant]
        env.close()
    assert np.array_equal(commanded["plan"], instant)
    np.testing.assert_allclose(commanded["most-margin"].sum(axis=0), [0.0, 0.0, weight], atol=0.5)
    assert not np.allclose(commanded["most-margin"], commanded["plan"], atol=1.0)


@pytest.mark.slow
def test_the_privileged_expert_climbs_the_obstacles_seed_12_with_the_most_margin_fallback():
    """The one feasible draw of the robustness study the privileged expert loses with the plan's
    forces as its fallback (mu 0.75, 2.84 kg, servos at 0.88): a toe slides as leg 0 lifts in the
    last rounds; with the forces of most margin it climbs."""
    outcomes = {}
    for fallback in ("plan", "most-margin"):
        env = TwoWallClimbEnv("obstacle", randomize=True, expert_knowledge="privileged",
                              expert_fallback=fallback)
        outcomes[fallback] = play(env, lambda _, env=env: env.expert_action(), seed=12)
        env.close()
    assert outcomes["plan"].outcome == "slips"
    assert outcomes["most-margin"].outcome == "climbs", outcomes["most-margin"].reason
