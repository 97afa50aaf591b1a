"""Cost of one control step of the simulator and of one ``TwoWallClimb-v0`` step against the bare
``stepSimulation`` calls they contain.

Issue 4's target: an environment step costs at most 1.3x its ``substeps`` bare ``stepSimulation``
calls (~1,000 steps/s at 8 substeps of 1/240 s on one core), without rendering.

Part 1, the simulator alone:

Every sample starts from the same saved state (the robot braced between the parallel walls with
the force planner's servo targets, the preload built up), so the physics each variant pays for
is the same: six loaded toe contacts.
"bare" times only the ``stepSimulation`` calls, with the saved state's servo torques re-applied
(untimed) before each, so that the robot stays on the walls as it does under the PD loop. The
variants are timed round-robin, so a load change on the machine hits them alike.

Part 2, the environment: the expert climbs the steps scenario for ``--env-steps`` steps (after one
untimed pass that fills the controller's per-step kinematics cache, as every episode after the
first finds it). Each ``env.step`` is timed whole, and ``pybullet.stepSimulation`` is wrapped to
time the bare physics calls inside that same step, so "x bare" compares like with like: the same
contacts, the same robot state. ``expert_action`` (the plan's forces projected onto the safe set
at the measured stance) is timed separately and reported on its own and together with the step.

Part 3, the environment's configuration against the reference (240 Hz physics, 8 substeps per
control step, PyBullet's 50 contact-solver iterations, the toes' friction anchor on, the Python PD
loop: the environment until 2026-12-19): two environments, one of each, climb the steps scenario
with the expert's actions, their ``env.step`` calls timed alternately (so a load change hits both
alike); the last line is the ratio of the medians. The candidate is the environment's defaults
(:class:`climb_env.EnvSettings`: the anchor off) unless the ``--fast-*`` options say otherwise.

    python bench/env_step.py [--samples 300] [--substeps 8] [--env-steps 1500]
                             [--fast-substeps 8] [--fast-solver-iterations 50]
                             [--fast-friction-anchor | --no-fast-friction-anchor]
                             [--projection-solver clarabel|generated]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import pybullet as pb

from climb_env import EnvSettings
from climb_env.sim import ClimbSim
from planner import LEFT_LEGS, PROJECTION_SOLVERS, ForcePlanner, Hexapod, Stance, scenarios


def braced_stance(terrain, hexapod: Hexapod) -> Stance:
    """All six toes on the walls, each at the projection of its workspace centre onto its contact
    region (the simulated face is a toe radius behind it), the body at the terrain's start."""
    params, com = hexapod.params, terrain.start_com
    toes, normals = np.empty((6, 3)), np.empty((6, 3))
    for leg in range(6):
        normals[leg], offset = terrain.regions_on("left" if leg in LEFT_LEGS else "right")[0].plane()
        centre = com + params.workspace_centers()[leg]
        toes[leg] = centre - (normals[leg] @ centre - offset) * normals[leg]
    return Stance.from_pose(hexapod, toes, normals, com)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=300, help="timed control steps per variant")
    parser.add_argument("--substeps", type=int, default=8, help="physics substeps per control step")
    parser.add_argument("--env-steps", type=int, default=1500, help="timed environment steps (parts 2, 3)")
    defaults = EnvSettings()
    parser.add_argument("--fast-substeps", type=int, default=defaults.substeps,
                        help="the candidate's substeps (part 3; default: the environment's)")
    parser.add_argument("--fast-solver-iterations", type=int, default=defaults.solver_iterations,
                        help="the candidate's contact-solver iterations (part 3; default: the environment's)")
    parser.add_argument("--fast-friction-anchor", action=argparse.BooleanOptionalAction,
                        default=defaults.friction_anchor,
                        help="the candidate's toe friction anchor (part 3; default: the environment's)")
    parser.add_argument("--projection-solver", choices=PROJECTION_SOLVERS, default=defaults.projection_solver,
                        help="how the expert's projection is solved (part 2; default: the environment's)")
    args = parser.parse_args()

    hexapod = Hexapod()
    terrain = scenarios.parallel()
    sim = ClimbSim(terrain, hexapod.params, substeps=args.substeps)
    stance = braced_stance(terrain, hexapod)
    plan = ForcePlanner(hexapod).solve(stance)
    if not plan.found:
        raise RuntimeError(f"the force planner found no bracing forces: {plan.reason}")
    sim.reset(stance.com, stance.rotation_body_to_world, stance.joint_angles, plan.joint_targets)
    for _ in range(10):
        sim.step()
    client, n = sim.client_id, sim.substeps
    saved = pb.saveState(physicsClientId=client)

    robot, joints = sim.robot_id, sim.joint_ids
    held_torques = sim.applied_torques.ravel().tolist()

    def bare() -> float:
        # The servo torques of the saved state re-applied, untimed, before each substep: without
        # them the robot drops off the walls at once, and contact-free substeps cost a third.
        elapsed = 0.0
        for _ in range(n):
            pb.setJointMotorControlArray(robot, joints, pb.TORQUE_CONTROL, forces=held_torques,
                                         physicsClientId=client)
            start = time.perf_counter()
            pb.stepSimulation(physicsClientId=client)
            elapsed += time.perf_counter() - start
        return elapsed

    def step_with_contacts() -> None:
        sim.step()
        sim.toe_contacts()

    def step_with_observation() -> None:
        sim.step()
        sim.toe_contacts()
        sim.body_state()
        sim.joint_states()
        sim.toe_positions()
        sim.peak_torques  # noqa: B018 -- a property that computes

    variants = {
        f"bare stepSimulation x{n}": bare,
        "control step (PD every substep)": sim.step,
        "  + contact readout": step_with_contacts,
        "  + contacts, body, joints, toes, torques": step_with_observation,
    }
    times = {name: [] for name in variants}
    for _ in range(args.samples):
        for name, run in variants.items():
            pb.restoreState(saved, physicsClientId=client)
            sim.sync()
            start = time.perf_counter()
            inner = run()
            times[name].append(inner if inner is not None else time.perf_counter() - start)
    sim.close()

    bare_time = np.median(times[f"bare stepSimulation x{n}"])
    print(f"{args.samples} samples per variant, {n} substeps of {sim.time_step:.5f} s, braced on "
          f"'{terrain.name}' (median per control step)")
    print(f"{'variant':44s} {'ms/step':>8s} {'steps/s':>8s} {'x bare':>7s}")
    for name, samples in times.items():
        median = np.median(samples)
        print(f"{name:44s} {1e3 * median:8.3f} {1 / median:8.0f} {median / bare_time:7.2f}")
    print("target: control step <= 1.30 x bare")
    print()
    bench_env(args.env_steps, args.substeps, args.projection_solver)
    print()
    bench_reference(args.env_steps, args.fast_substeps, args.fast_solver_iterations,
                    args.fast_friction_anchor)


def bench_env(n_steps: int, substeps: int, projection_solver: str = "clarabel") -> None:
    """Part 2 of the module docstring."""
    from climb_env import TwoWallClimbEnv

    bare_time = [0.0]
    original = pb.stepSimulation

    def timed_step_simulation(*args, **kwargs):
        start = time.perf_counter()
        result = original(*args, **kwargs)
        bare_time[0] += time.perf_counter() - start
        return result

    env = TwoWallClimbEnv("steps", substeps=substeps, control_hz=240.0 / substeps,
                          projection_solver=projection_solver)
    env.reset(seed=0)
    n_steps = min(n_steps, env.controller.n_steps - 1)
    for _ in range(n_steps):  # untimed: fills the controller's kinematics cache
        env.step(env.expert_action())
    env.reset(seed=0)
    step_times, bare_times, expert_times = [], [], []
    pb.stepSimulation = timed_step_simulation
    try:
        for _ in range(n_steps):
            start = time.perf_counter()
            action = env.expert_action()
            expert_times.append(time.perf_counter() - start)
            bare_time[0] = 0.0
            start = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            step_times.append(time.perf_counter() - start)
            bare_times.append(bare_time[0])
            if terminated or truncated:
                break
    finally:
        pb.stepSimulation = original
    env.close()
    step, bare, expert = (np.median(t) for t in (step_times, bare_times, expert_times))
    print(f"TwoWallClimb-v0 'steps', expert actions, {len(step_times)} steps, {substeps} substeps, "
          f"the expert's projection by {projection_solver} (median per step)")
    print(f"{'variant':44s} {'ms/step':>8s} {'steps/s':>8s} {'x bare':>7s}")
    rows = ((f"bare stepSimulation x{substeps} inside env.step", bare),
            ("env.step (PD, contacts, observation, reward)", step),
            ("expert_action (plan projected at stance)", expert),
            ("env.step + expert_action", step + expert))
    for name, median in rows:
        print(f"{name:44s} {1e3 * median:8.3f} {1 / median:8.0f} {median / bare:7.2f}")
    print("target: env.step <= 1.30 x bare")


def bench_reference(n_steps: int, substeps: int, solver_iterations: int, friction_anchor: bool) -> None:
    """Part 3 of the module docstring."""
    from climb_env import TwoWallClimbEnv

    anchor = "anchor on" if friction_anchor else "anchor off"
    configs = {"reference (8 substeps, 50 iterations, anchor on)":
                   dict(substeps=8, solver_iterations=50, friction_anchor=True),
               f"candidate ({substeps} substeps, {solver_iterations} iterations, {anchor})":
                   dict(substeps=substeps, solver_iterations=solver_iterations,
                        friction_anchor=friction_anchor)}
    envs = {name: TwoWallClimbEnv("steps", **config) for name, config in configs.items()}
    times: dict[str, list[float]] = {name: [] for name in envs}
    try:
        for env in envs.values():
            env.reset(seed=0)
        for _ in range(n_steps):
            for name, env in envs.items():
                action = env.expert_action()
                start = time.perf_counter()
                _, _, terminated, truncated, _ = env.step(action)
                times[name].append(time.perf_counter() - start)
                if terminated or truncated:
                    env.reset(seed=0)
    finally:
        for env in envs.values():
            env.close()
    medians = {name: float(np.median(t)) for name, t in times.items()}
    print(f"TwoWallClimb-v0 'steps', expert actions, {n_steps} steps each, alternating (median per step)")
    for name, median in medians.items():
        print(f"{name:56s} {1e3 * median:8.3f} ms {1 / median:8.0f} steps/s")
    reference, candidate = medians.values()
    print(f"load average: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"speed-up over the reference: {reference / candidate:.2f}x")


if __name__ == "__main__":
    main()
