"""Benchmark: executing actions with sim/executor.py (pybullet DIRECT mode).

Prints (1) the simulation speed during execution, in simulated seconds per wall-clock second (target: at least 10
times real time), for push and take down of the orange (the paper's scene 3) and put on top (scene 2): over the
stepping alone (the physics, the contact reading and the event chain recorder,
without the IK and path planning of the moves), also per CPU second of the process (which other work on a shared
machine does not take), and over the whole run; and the CPU microseconds the contact reading takes a step; each beside the
baseline that reads the contacts of every pair of bodies every step (``run(..., read_all=True)``) instead of the pairs
bound to the action's roles, with the ratios; and
(2) one inverse kinematics solve (``solve_ik``, started at READY, target: under 5 ms) over the grounded hand poses of
those actions, beside pybullet's plain ``calculateInverseKinematics`` at its default settings, with both median
position errors by forward kinematics. On a shared machine the best of ROUNDS runs is the least disturbed one (as in
the other benchmarks, after Python's timeit); the median is printed too. Run: ``python benchmarks/bench_sim.py``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.executor import open_world, prepare, run  # noqa: E402  (first: it imports pybullet quietly)

import pybullet as p  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from reasoner.knowledge import load_knowledge_base  # noqa: E402
from sim.robot.arm import READY, kept_state, pose_distance, reset_joints, solve_ik, tcp_pose  # noqa: E402

SCENES = Path(__file__).resolve().parents[1] / "scenes" / "sim"
EXECUTIONS = (("scene3.json", "push", "orange", None, None), ("scene2.json", "put_on_top", "apple", None, "blue_plate"),
              ("scene3.json", "take_down", "orange", None, None))
ROUNDS = 5
SPEED_TARGET = 10.0  # simulated seconds per wall second
IK_TARGET = 0.005  # seconds
IK_REPEATS = 20


def timed_run(kb, scene: str, action: str, main: str, primary, secondary, read_all: bool) -> dict:
    """One execution's timings (``Execution.timings``), its steps and its success."""
    with open_world(SCENES / scene) as world:
        plan = prepare(world, kb, action, main, primary, secondary)
        result = run(world, plan, read_all=read_all)
    return dict(result.timings, steps=result.steps, success=result.success)


def speeds(runs: list[dict]) -> dict[str, tuple[float, float]]:
    """Best and median of each speed figure over ``runs``: simulated seconds per wall second over the whole run and
    over the stepping alone, per CPU second of the whole run, and the microseconds of contact reading a step."""
    figures = {"whole": [r["real_time_factor"] for r in runs], "stepping": [r["stepping_factor"] for r in runs],
               "stepping_cpu": [r["stepping_cpu_factor"] for r in runs]}
    best = {name: (max(values), float(np.median(values))) for name, values in figures.items()}
    reading = [r["watching_cpu"] / r["steps"] * 1e6 for r in runs]
    best["reading"] = (min(reading), float(np.median(reading)))
    return best


def bench_speed(kb) -> None:
    print(f"simulation speed during execution, simulated s per wall s (best and median of {ROUNDS} runs each way, "
          f"interleaved; target {SPEED_TARGET:g} x real time):")
    for scene, action, main, primary, secondary in EXECUTIONS:
        runs = {False: [], True: []}
        for _ in range(ROUNDS):
            for read_all in (False, True):
                runs[read_all].append(timed_run(kb, scene, action, main, primary, secondary, read_all))
        assert all(r["success"] for both in runs.values() for r in both), f"{action} on {scene} failed"
        bound, every = speeds(runs[False]), speeds(runs[True])
        first = runs[False][0]
        print(f"  {action} ({scene}, {first['simulated']:.2f} s simulated, {first['steps']} steps):")
        for name, figures in (("bound pairs", bound), ("every pair ", every)):
            print(f"    {name}: stepping {figures['stepping'][0]:5.1f} x (median {figures['stepping'][1]:5.1f}; per "
                  f"CPU second {figures['stepping_cpu'][0]:5.1f} x), whole run {figures['whole'][0]:4.1f} x (median "
                  f"{figures['whole'][1]:4.1f}); reading contacts {figures['reading'][0]:4.0f} us of CPU a step "
                  f"(median {figures['reading'][1]:4.0f})")
        stepping, cpu = bound["stepping"][0], bound["stepping_cpu"][0]
        print(f"    bound / every pair: stepping {stepping / every['stepping'][0]:.2f} x as fast "
              f"({cpu / every['stepping_cpu'][0]:.2f} x per CPU second), contact reading "
              f"{every['reading'][0] / bound['reading'][0]:.1f} x cheaper; target "
              f"{'met' if stepping >= SPEED_TARGET else 'MISSED'} over the stepping (per CPU second "
              f"{'met' if cpu >= SPEED_TARGET else 'MISSED'})")


def grounded_poses(kb) -> list[tuple[np.ndarray, np.ndarray]]:
    """The hand poses (position, rotation) of the benchmark's executions: each move's grounded target with the hand
    rotation the plan chose."""
    poses = []
    for scene, action, main, primary, secondary in EXECUTIONS:
        with open_world(SCENES / scene) as world:
            plan = prepare(world, kb, action, main, primary, secondary)
            poses += [(np.array(step.target), np.array(plan.rotation)) for step in plan.grounded
                      if step.target is not None]
    return poses


def bench_ik(kb) -> None:
    poses = grounded_poses(kb)
    ours, plain, our_errors, plain_errors = [], [], [], []
    with open_world(SCENES / "scene3.json") as world:
        arm = world.arm
        for position, rotation in poses:
            quaternion = Rotation.from_matrix(rotation).as_quat().tolist()
            for _ in range(IK_REPEATS):
                start = time.perf_counter()
                q = solve_ik(arm, position, rotation, start=READY)
                ours.append(time.perf_counter() - start)
                with kept_state(arm):
                    reset_joints(arm, READY)
                    start = time.perf_counter()
                    solution = p.calculateInverseKinematics(arm.body, arm.tcp, position.tolist(), quaternion,
                                                            physicsClientId=world.client)
                    plain.append(time.perf_counter() - start)
                    reset_joints(arm, np.array(solution)[list(arm.ik_columns)])
                    plain_errors.append(pose_distance(*tcp_pose(arm), position, rotation)[0])
                    reset_joints(arm, q)
                    our_errors.append(pose_distance(*tcp_pose(arm), position, rotation)[0])
    t_ours, t_plain = float(np.median(ours)), float(np.median(plain))
    print(f"one inverse kinematics solve over the {len(poses)} grounded hand poses ({IK_REPEATS} times each, "
          f"from READY):")
    print(f"  solve_ik: median {t_ours * 1e3:.2f} ms, best {min(ours) * 1e3:.2f} ms (target {IK_TARGET * 1e3:g} ms: "
          f"{'met' if t_ours < IK_TARGET else 'MISSED'}); median position error {np.median(our_errors) * 1e3:.3f} mm")
    print(f"  calculateInverseKinematics, default settings: median {t_plain * 1e3:.2f} ms; median position error "
          f"{np.median(plain_errors) * 1e3:.1f} mm")
    print(f"  ratio of times solve_ik / plain: {t_ours / t_plain:.1f}")


if __name__ == "__main__":
    knowledge = load_knowledge_base()
    bench_speed(knowledge)
    bench_ik(knowledge)
