"""Facts about TwoWallClimb-v0: the spaces follow the contract, the expert climbs, zero forces fall."""


import importlib.util

import gymnasium as gym
import numpy as np
import pybullet as pb
import pytest

import climb_env  # noqa: F401 -- registers TwoWallClimb-v0
from climb_env import OBS_SIZE, REWARD_TERMS, InvalidValueError, SafetyFilter, TwoWallClimbEnv
from climb_env.gait import SWING_PHASES
from planner import PostureSettings, Stance, StanceMatrices, plan_climb, scenarios, terrain_suite
from planner.generated import compiler


def run_expert(env, max_steps: int = 100_000) -> dict:
    """Play the expert to the end; the episode's record."""
    u = env.unwrapped
    _, info = env.reset(seed=0)
    peak, costs, steps, heights = 0.0, 0.0, 0, []
    terminated = truncated = False
    while not (terminated or truncated) and steps < max_steps:
        _, reward, terminated, truncated, info = env.step(u.expert_action())
        peak = max(peak, float(u.sim.peak_torques.max()))
        costs += info["cost"]
        heights.append(u.sim.body_state().position[2])
        steps += 1
    return {"info": info, "peak": peak, "costs": costs, "steps": steps, "heights": np.array(heights),
            "terminated": terminated, "truncated": truncated, "env": u}


@pytest.fixture(scope="module")
def steps_climb():
    env = gym.make("TwoWallClimb-v0", scenario="steps")
    record = run_expert(env)
    yield record
    env.close()


def test_the_expert_climbs_the_steps_to_success(steps_climb):
    info, u = steps_climb["info"], steps_climb["env"]
    assert steps_climb["terminated"] and not steps_climb["truncated"]
    assert info["is_success"], info.get("termination_reason")
    assert steps_climb["steps"] == u.controller.n_steps
    # The body reached the plan's goal height (the legs sag it by about a centimetre).
    assert steps_climb["heights"][-1] == pytest.approx(u.plan.com[-1, 2], abs=0.03)
    assert steps_climb["heights"][-1] - steps_climb["heights"][0] > 0.5


def test_the_expert_neither_slips_nor_saturates_a_servo(steps_climb):
    u = steps_climb["env"]
    assert steps_climb["info"]["max_slip"] < 0.006  # loaded stance toes, over the whole climb [m]
    assert steps_climb["peak"] < 0.8 * u.hexapod.params.tau_max
    assert steps_climb["costs"] < 0.02 * steps_climb["steps"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["parallel", "angled", "obstacle"])
def test_the_expert_climbs_every_built_in_scenario(name):
    env = gym.make("TwoWallClimb-v0", scenario=name)
    record = run_expert(env)
    env.close()
    assert record["info"]["is_success"], record["info"].get("termination_reason")
    assert record["info"]["max_slip"] < 0.010
    assert record["peak"] < record["env"].hexapod.params.tau_max


def test_forces_the_walls_cannot_hold_make_a_toe_slip():
    """The action matters: asking every toe for the largest push and no friction (a set that does
    not carry the weight), or uniformly random forces, ends the episode with a slip within steps."""
    env = gym.make("TwoWallClimb-v0", scenario="parallel")
    u = env.unwrapped
    env.reset(seed=0)
    push = u.forces_to_action(np.zeros((6, 3)))
    push[0::3] = 1.0
    rng = np.random.default_rng(0)
    for action in (lambda: push, lambda: rng.uniform(-1.0, 1.0, 18).astype(np.float32)):
        env.reset(seed=0)
        steps, terminated, truncated = 0, False, False
        while not (terminated or truncated) and steps < 60:
            _, _, terminated, truncated, info = env.step(action())
            steps += 1
        assert terminated and not info["is_success"] and steps < 60
        assert info["termination_reason"].startswith(("fall", "slip"))
    env.close()


def test_gymnasium_check_env_passes_with_its_default_arguments():
    """Render checks included: on a headless machine (CI) the environment declares only the modes
    it can show, so check_env makes it in rgb_array mode and never opens a GUI."""
    from gymnasium.utils.env_checker import check_env

    env = gym.make("TwoWallClimb-v0", scenario="parallel")
    check_env(env.unwrapped)
    env.close()


@pytest.fixture
def headless(monkeypatch):
    from climb_env.sim import display_available

    monkeypatch.delenv("DISPLAY", raising=False)
    display_available.cache_clear()
    yield
    display_available.cache_clear()


def test_human_rendering_without_a_display_is_a_clear_error(headless):
    with pytest.raises(InvalidValueError, match="rgb_array") as caught:
        gym.make("TwoWallClimb-v0", scenario="parallel", render_mode="human")
    assert caught.value.name == "render_mode"
    env = gym.make("TwoWallClimb-v0", scenario="parallel")
    assert env.metadata["render_modes"] == ["rgb_array"]
    env.close()


def test_stable_baselines3_check_env_passes():
    from stable_baselines3.common.env_checker import check_env

    env = TwoWallClimbEnv("parallel")
    check_env(env, warn=True)
    env.close()


def test_spaces_follow_the_contract():
    env = gym.make("TwoWallClimb-v0", scenario="steps")
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (18,), np.float32)
    assert env.observation_space.shape == (OBS_SIZE,) and env.observation_space.dtype == np.float32
    obs, info = env.reset(seed=1)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    u = env.unwrapped
    obs, reward, _, _, info = env.step(u.expert_action())
    assert reward == pytest.approx(sum(info[k] for k in REWARD_TERMS))
    assert info["cost"] in (0.0, 1.0) and {"s_mu", "s_tau", "is_success"} <= set(info)
    command = u.command
    body = u.sim.body_state()
    np.testing.assert_allclose(obs[0:3], body.position - command.com, atol=1e-6)
    np.testing.assert_allclose(obs[12:30], u.sim.joint_states()[0].ravel(), atol=1e-6)
    np.testing.assert_array_equal(obs[72:78], command.in_stance)
    assert obs[79:86].sum() == 1.0 and obs[79] == 1.0  # the first phase: unload
    env.close()


def test_actions_map_onto_the_documented_force_ranges():
    env = gym.make("TwoWallClimb-v0", scenario="parallel")
    u = env.unwrapped
    env.reset(seed=0)
    frames = u.command.frames
    top = np.tile([1.0, 1.0, -1.0], 6).astype(np.float32)
    forces = u.action_to_forces(top)
    local = np.einsum("lij,lj->li", frames, forces)
    np.testing.assert_allclose(local[:, 0], u.settings.normal_force_range[1])
    np.testing.assert_allclose(local[:, 1], u.settings.tangent_force_max)
    np.testing.assert_allclose(local[:, 2], -u.settings.tangent_force_max)
    assert u.settings.normal_force_range == (0.0, 160.0) and u.settings.tangent_force_max == 80.0
    # The left wall's normal is +x, the right's -x: a normal push is wall -> robot.
    assert np.all(forces[:3, 0] > 0) and np.all(forces[3:, 0] < 0)
    a = env.action_space.sample()
    np.testing.assert_allclose(u.forces_to_action(u.action_to_forces(a)), a, atol=1e-6)
    env.close()


@pytest.mark.parametrize("tracks", [True, False])
def test_expert_is_the_plan_made_safe_or_the_force_planner_at_the_measured_stance(tracks):
    env = gym.make("TwoWallClimb-v0", scenario="parallel", expert_tracks_plan=tracks)
    u = env.unwrapped
    env.reset(seed=0)
    for _ in range(3):
        env.step(u.expert_action())
    stance = u.measured_stance()
    np.testing.assert_allclose(stance.toes, u.sim.toe_positions())
    np.testing.assert_array_equal(stance.in_stance, u.command.in_stance)
    forces = u.action_to_forces(u.expert_action())
    loaded = u.expert_planners[0].settings
    if tracks:   # the plan's forces of the upcoming instant, projected at the measured stance
        planned = u.controller.plan.forces[u.command.instant]
        result = u.expert_projector.project(stance, planned, loaded.s_mu, loaded.min_s_tau,
                                            loaded.min_normal_force, loaded.max_normal_force,
                                            loaded.max_tangent_force)
        assert result.feasible
        assert np.abs(result.forces - planned).max() < 5.0   # the plan, nudged to balance here
    else:
        result = u.expert_planners[0].solve(stance)
        assert result.found
    np.testing.assert_allclose(forces[stance.in_stance], result.forces[stance.in_stance], atol=1e-3)
    # Equilibrium: the walls carry the robot's weight.
    assert forces.sum(axis=0)[2] == pytest.approx(u.hexapod.params.weight, rel=1e-3)
    env.close()


def test_while_a_landing_leg_preloads_the_expert_takes_the_optimum_not_the_lifted_instants_forces():
    env = gym.make("TwoWallClimb-v0", scenario="parallel")
    u = env.unwrapped
    env.reset(seed=0)
    preload = next(s for s in u.controller.segments if s.phase == "preload")
    for _ in range(preload.start + 1):
        env.step(u.expert_action())
    stance = u.measured_stance()
    assert stance.in_stance.all() and not u.controller.plan.in_stance[u.command.instant].all()
    forces = u.action_to_forces(u.expert_action())
    optimum = u.expert_planners[0].solve(stance)
    assert optimum.found
    np.testing.assert_allclose(forces, optimum.forces, atol=1e-3)
    landing = np.flatnonzero(~u.controller.plan.in_stance[u.command.instant])[0]
    assert forces[landing] @ stance.normals[landing] > 1.2 * u.settings.expert_min_normal_force
    env.close()


def test_the_expert_action_is_a_balanced_force_set_as_executed():
    # The shipped angled plan's six-leg stances at a round's first push ask for the most normal
    # force; whatever the expert asks must survive the action's box, so the executed forces still
    # balance the load at the measured stance (clipping them leaves a net sideways force).
    env = gym.make("TwoWallClimb-v0", scenario="angled")
    u = env.unwrapped
    env.reset(seed=0)
    largest, push = 0.0, u.controller.instant_start(6)
    for _ in range(push + 3):
        stance = u.measured_stance()
        action = u.expert_action()
        forces = u.action_to_forces(action)
        if u.expert_planners[0].solve(stance).found:
            mats = StanceMatrices.of(u.hexapod, stance)
            wrench = mats.equilibrium @ mats.to_local(forces).ravel() + mats.load
            np.testing.assert_allclose(wrench[:3], 0.0, atol=1e-3 * u.hexapod.params.weight)
            np.testing.assert_allclose(wrench[3:], 0.0, atol=1e-3 * u.hexapod.params.weight)
            largest = max(largest, float(np.abs(action).max()))
        env.step(action)
    assert largest > 0.99  # the bound was reached: the test exercised it
    env.close()


def test_the_swing_follows_the_bodys_turn_only_in_the_phases_asked_for():
    """The same expert actions on parallel (seed 0) up to the first landing: the servo targets with
    the turn correction confined to the approach and the preload (the default) are bit for bit those without
    it until the first approach step, and differ there; with it over the whole swing they differ
    already while the toe lifts and crosses."""
    settings = {"off": {"swing_rotation_correction": False}, "landing": {},  # the default
                "whole swing": {"swing_turn_phases": (*SWING_PHASES, "preload")}}
    envs = {name: TwoWallClimbEnv("parallel", **fields) for name, fields in settings.items()}
    for env in envs.values():
        env.reset(seed=0)
    reference = envs["off"]
    phases, step = {"before the approach": [], "approach": []}, 0
    while (phase := reference.controller.command(step).phase) != "preload":
        action, step = reference.expert_action(), step + 1
        for env in envs.values():
            env.step(action)
        key = "approach" if phase == "approach" else "before the approach"
        if phase not in ("unload", "push", "settle"):
            phases[key].append({name: env.sim.joint_targets for name, env in envs.items()})
    for env in envs.values():
        env.close()
    assert phases["before the approach"] and phases["approach"]
    for targets in phases["before the approach"]:
        np.testing.assert_array_equal(targets["landing"], targets["off"])
    assert any(np.any(t["whole swing"] != t["off"]) for t in phases["before the approach"])
    assert any(np.any(t["landing"] != t["off"]) for t in phases["approach"])


def test_nan_action_is_a_clear_error():
    env = gym.make("TwoWallClimb-v0", scenario="parallel")
    env.reset(seed=0)
    action = np.zeros(18, np.float32)
    action[4] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        env.step(action)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(17, np.float32))
    env.close()


def _trajectory(seed: int, steps: int = 40) -> np.ndarray:
    env = gym.make("TwoWallClimb-v0", scenario="parallel", randomize=True)
    u = env.unwrapped
    obs, _ = env.reset(seed=seed)
    rows = [obs]
    for _ in range(steps):
        obs, *_ = env.step(u.expert_action())
        rows.append(obs)
    env.close()
    return np.array(rows)


@pytest.mark.parametrize("knowledge", ["nominal", "payload", "privileged"])
def test_the_expert_knows_the_drawn_walls_payload_and_servos_only_when_privileged(knowledge):
    env = TwoWallClimbEnv("parallel", randomize={"mu": (0.6, 0.7), "payload": (2.0, 2.0),
                                                 "stiffness_scale": (0.85, 0.85)},
                          expert_knowledge=knowledge)
    env.reset(seed=0)
    stance = env.measured_stance()
    nominal_gains = np.asarray(env.plan.params.joint_stiffness, dtype=float)
    if knowledge == "privileged":
        np.testing.assert_allclose(stance.mu, env.drawn["mu"])
        assert stance.payload == 2.0
        np.testing.assert_allclose(env.controller.joint_stiffness, 0.85 * nominal_gains)
    else:  # the walls the environment was made with, the nominal servos; "payload": the drawn payload
        np.testing.assert_allclose(stance.mu, [env.terrain.region(r).mu for r in env.plan.instant_regions[0]])
        assert stance.payload == (2.0 if knowledge == "payload" else env.plan.payload)
        assert env.plan.payload == 0.0
        np.testing.assert_allclose(env.controller.joint_stiffness, nominal_gains)
    env.close()


def test_the_measured_stance_is_the_checked_one_read_once_per_step_and_knowledge():
    """``measured_stance()`` skips the checks of data the environment has checked (Stance.trusted)
    and is read once per step: every field, its contact frames and its derived matrices are those
    of the checked construction from the same readout, bit for bit; the next step reads a new one."""
    env = TwoWallClimbEnv("steps", randomize={"payload": (1.0, 1.0)})
    env.reset(seed=0)
    for step in range(40):
        stance = env.measured_stance()
        assert env.measured_stance() is stance and env.measured_stance("payload") is not stance
        checked = Stance(*(getattr(stance, name) for name in (
            "toes", "normals", "joint_angles", "in_stance", "mu", "com", "rotation_body_to_world",
            "payload", "acceleration")))
        for name in ("toes", "normals", "joint_angles", "in_stance", "mu", "com", "rotation_body_to_world",
                     "acceleration", "frames"):
            np.testing.assert_array_equal(getattr(stance, name), getattr(checked, name), err_msg=name)
        # the unit normals the checked construction makes of the upcoming command's footholds
        command = env.controller.command(step)
        np.testing.assert_array_equal(stance.normals,
                                      Stance(stance.toes, command.normals, stance.joint_angles).normals)
        ours, theirs = StanceMatrices.of(env.hexapod, stance), StanceMatrices.of(env.hexapod, checked)
        assert StanceMatrices.of(env.hexapod, stance) is ours
        np.testing.assert_array_equal(ours.equilibrium, theirs.equilibrium)
        np.testing.assert_array_equal(ours.torque_blocks, theirs.torque_blocks)
        np.testing.assert_array_equal(ours.load, theirs.load)
        env.step(env.expert_action())
        assert env.measured_stance() is not stance
    env.close()


@pytest.mark.skipif(compiler() is None or importlib.util.find_spec("qocogen") is None,
                    reason="no qocogen or C compiler for the generated solver")
def test_the_generated_projection_solver_gives_the_experts_forces_and_is_the_filters_default():
    """``projection_solver="generated"``: along the steps climb the expert's forces are those of the
    Clarabel environment at the same stance within 0.01 N (the two environments step in lockstep on
    the Clarabel expert's actions), and a SafetyFilter on it solves with the generated solver."""
    generated, reference = (TwoWallClimbEnv("steps", projection_solver=name)
                            for name in ("generated", "clarabel"))
    for env in (generated, reference):
        env.reset(seed=0)
    for _ in range(150):
        np.testing.assert_allclose(generated.expert_world_forces(), reference.expert_world_forces(),
                                   atol=1e-2)
        action = reference.expert_action()
        generated.step(action)
        reference.step(action)
    assert generated.expert_projector.solver == "generated"
    assert SafetyFilter(generated).projector.solver == "generated"
    assert SafetyFilter(reference).projector.solver == "clarabel"
    with pytest.raises(InvalidValueError, match="projection_solver"):
        TwoWallClimbEnv("steps", projection_solver="cvxpy")
    for env in (generated, reference):
        env.close()


def test_a_privileged_teachers_forces_carry_the_drawn_payload_in_a_nominal_environment():
    """``expert_action(knowledge="privileged")`` in an environment whose expert knows only the
    nominal walls: its forces balance the drawn payload's weight as well (the load of the stance is
    ``(m + payload) (g + a)``, the same acceleration in both), the environment's own expert's do
    not, and the servo model stays the nominal one."""
    env = TwoWallClimbEnv("parallel", randomize={"mu": (0.9, 0.9), "payload": (2.5, 2.5),
                                                 "stiffness_scale": (0.85, 0.85)})
    env.reset(seed=0)
    assert env.measured_stance("privileged").payload == env.measured_stance("payload").payload == 2.5
    np.testing.assert_array_equal(env.measured_stance("payload").mu, env.measured_stance().mu)
    assert env.measured_stance().payload == env.measured_stance("nominal").payload == 0.0
    own, taught = env.expert_world_forces(), env.expert_world_forces("privileged")
    np.testing.assert_array_equal(env.expert_world_forces("nominal"), own)   # one solve per step each
    np.testing.assert_array_equal(env.expert_action(), env.forces_to_action(own))
    np.testing.assert_array_equal(env.expert_action("privileged"), env.forces_to_action(taught))
    stance, g = env.measured_stance(), env.hexapod.params.gravity
    vertical = g if stance.acceleration is None else g + stance.acceleration[2]
    assert taught[:, 2].sum() - own[:, 2].sum() == pytest.approx(2.5 * vertical, rel=1e-6)
    np.testing.assert_allclose(env.controller.joint_stiffness, env.plan.params.joint_stiffness)
    with pytest.raises(InvalidValueError, match="knowledge"):
        env.expert_action("oracle")
    env.close()


def test_the_body_carries_the_payload_its_plan_was_made_for():
    entry = next(e for e in terrain_suite() if e.family == "payload")
    plan = plan_climb(entry.terrain, entry.rounds, posture=PostureSettings(solver="bnb"),
                      payload=entry.payload)
    env = TwoWallClimbEnv(plan=plan)
    env.reset(seed=0)
    assert env.sim.total_mass() == pytest.approx(env.hexapod.params.mass + entry.payload)
    assert env.measured_stance().payload == entry.payload
    env.close()


def test_same_seed_gives_the_same_trajectory():
    first, second, other = _trajectory(3), _trajectory(3), _trajectory(4)
    np.testing.assert_array_equal(first, second)
    assert not np.array_equal(first, other)  # the seed draws mu, payload, stiffness and gap


def test_randomisation_draws_from_the_ranges():
    env = gym.make("TwoWallClimb-v0", scenario="parallel",
                   randomize={"mu": (0.6, 0.7), "payload": (0.5, 0.5), "wall_gap": (0.02, 0.02)})
    u = env.unwrapped
    env.reset(seed=0)
    drawn = u.drawn
    assert 0.6 <= drawn["mu"] <= 0.7 and drawn["payload"] == 0.5 and drawn["wall_gap"] == 0.02
    assert drawn["stiffness_scale"] is None  # not randomised: nominal
    assert u.sim.terrain.region(u.plan.instant_regions[0][0]).mu == pytest.approx(drawn["mu"])
    assert u.sim.total_mass() == pytest.approx(u.hexapod.params.mass + 0.5)
    assert u.sim.widen == pytest.approx(0.01)
    # The toes followed the walls: every toe in contact after the reset.
    assert u.sim.toe_contacts().in_contact.all()
    env.close()
    with pytest.raises(ValueError, match="unknown keys"):
        gym.make("TwoWallClimb-v0", scenario="parallel", randomize={"gravity": (1, 2)})


def test_a_custom_terrain_is_planned_when_the_env_is_made():
    terrain = scenarios.parallel(climb=0.1)
    env = gym.make("TwoWallClimb-v0", scenario=terrain)
    assert env.unwrapped.plan.found and env.unwrapped.plan.rounds == 1
    env.close()


def test_make_close_cycles_leave_no_client_or_memory_behind(check_create_close_cycles):
    def cycle() -> int:
        env = gym.make("TwoWallClimb-v0", scenario="parallel")
        env.reset(seed=0)
        env.step(env.action_space.sample())
        client = env.unwrapped.sim.client_id
        env.close()
        return client

    check_create_close_cycles(cycle, max_growth=30e6)


def test_runs_inside_subproc_vec_env():
    from stable_baselines3.common.vec_env import SubprocVecEnv

    def make():
        import gymnasium

        import climb_env  # noqa: F401, F811 -- the subprocess registers the env itself

        return gymnasium.make("TwoWallClimb-v0", scenario="parallel")

    vec = SubprocVecEnv([make, make])
    try:
        obs = vec.reset()
        assert obs.shape == (2, OBS_SIZE)
        for _ in range(5):
            actions = np.array(vec.env_method("expert_action"))
            obs, rewards, dones, infos = vec.step(actions)
        assert obs.shape == (2, OBS_SIZE) and not dones.any()
        assert all("cost" in info for info in infos)
    finally:
        vec.close()


def test_rgb_array_render_gives_an_image():
    env = gym.make("TwoWallClimb-v0", scenario="parallel", render_mode="rgb_array")
    env.reset(seed=0)
    image = env.render()
    env.close()
    assert image.shape == (240, 320, 3) and image.dtype == np.uint8 and image.std() > 5


def test_mu_override_and_an_explicit_plan():
    from climb_env import shipped_plan
    from climb_env.sim import TOE_FRICTION

    plan = shipped_plan("parallel")
    env = gym.make("TwoWallClimb-v0", plan=plan, mu=0.7)
    u = env.unwrapped
    env.reset(seed=0)
    # the given postures, their forces planned again within the expert's band of normal forces
    np.testing.assert_array_equal(u.plan.com, plan.com)
    np.testing.assert_array_equal(u.plan.toes, plan.toes)
    band = (u.settings.expert_min_normal_force, u.settings.expert_max_normal_force)
    assert u.plan.force_settings.preferred_normal_force == band
    assert gym.make("TwoWallClimb-v0", plan=u.plan).unwrapped.plan is u.plan  # it has the band already
    for wall in u.sim.wall_ids:
        friction = pb.getDynamicsInfo(wall, -1, physicsClientId=u.sim.client_id)[1]
        assert friction * TOE_FRICTION == pytest.approx(0.7)
    assert u.measured_stance().mu == pytest.approx(np.full(6, 0.7))
    env.close()
