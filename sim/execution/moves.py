"""Running the bound primitives of a prepared action on the simulated arm: move, grasp and release.

World frame, metres. A move(object, T) goes to T applied to the object's pose when the move starts: its grounded
target moved by the displacement the simulation has tracked since the grounding (so that the retreat after a place
starts where the object now is), with the hand rotation the plan chose for the whole action. Targets farther than
TRANSIT_DISTANCE are reached by a transit, nearer ones by a straight Cartesian segment. A transit goes to the goal's
IK (of the solutions started at the current configuration and at READY with the wrist turned, the one the arm
reaches soonest) along the straight line in joint space when every configuration on it keeps the planner's
clearance, else along a path planned with RRTConnect (``plan_joint_path``); to PRE_LIFT above the target and
straight down when the target itself is too close to something to plan to; and after a straight rise when the hand
is too close to something to plan from. The empty hand transits at full speed, a loaded one at half (the speed
``grasp_force`` allows for), contact moves at a tenth. Three moves need contact, which the physics tells:

* From the side (pushing), the move to the object (p = 0) is guarded: the closed hand comes along -a at the object's
  centre height until it touches the object; the push then moves the hand from there along -a by the push offset.
* A move relative to another object while the hand holds the main (to above the secondary) ends with the main
  lowered straight down until it touches that object, so that it is put down, not dropped, before the release (the
  event chains of pick and place, put on top and take down have the main touch the secondary while the hand holds it).
* After a grasp, the move that lifts the main checks that the main came along: if it is no longer in the hand, or
  still on its support, the grasp slipped.

Objects move only through contact with the hand: nothing is welded, no object's pose is ever set.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
import pybullet as p

from reasoner.errors import SimulationError
from sim.robot.arm import READY, command_joints, configuration, solve_ik, tcp_pose
from sim.robot.gripper import close_gripper, grasp_force, open_gripper, step_simulation
from sim.robot.motion import (MOTION_CHECK_STEP, cartesian_path, collision_scene, densify, first_collision, follow_path,
                              plan_joint_path)

from .hand import hand_touches
from .plan import Plan, World
from .watch import Failure, Reached, Watch

UP = np.array([0.0, 0.0, 1.0])
#: Targets farther than this (m) from the TCP are reached by a planned transit, nearer ones by a straight segment.
TRANSIT_DISTANCE = 0.2
#: How far above a transit's target (m) its pre-pose is, when the target itself is too close to something to plan to.
PRE_LIFT = 0.1
#: Fractions of the joint velocity limits: transits of the empty hand, other moves in free space (the speed
#: grasp_force allows for), and moves that make or keep contact.
TRANSIT_SPEED = 1.0
SPEED = 0.5
CONTACT_SPEED = 0.1
#: Largest change of any joint (rad) between two configurations checked on a straight joint path: the planner's
#: MOTION_CHECK_STEP over the seven joints.
LINE_STEP = MOTION_CHECK_STEP / math.sqrt(7)
#: RRTConnect's time limit per transit (s).
PLANNING_TIME = 5.0
#: A7's positions (rad) in the READY starts of a transit goal's IK, besides the current configuration.
IK_WRIST_TURNS = (0.0, math.pi / 2, -math.pi / 2)
#: Placing: the gap (m) the lowered main is brought to, and the lowering steps at most.
PLACE_GAP = 0.0005
PLACE_TRIES = 3
#: The force (N per finger) that closes the hand into a paddle for pushing, and the steps the arm gets to settle
#: after a guarded move stops.
FIST_FORCE = 10.0
SETTLE_STEPS = 24


class Motion:
    """The executor's state while it runs one plan: the hand rotation, the object held, the seconds spent planning."""

    def __init__(self, world: World, plan: Plan, watch: Watch):
        self.world, self.plan, self.watch = world, plan, watch
        self.arm = world.arm
        self.rotation = np.array(plan.rotation)
        self.side = plan.action.approach == "side"
        self.main = plan.entry.bindings["main"]
        self.support = plan.scene_graph.object(self.main).on
        self.held: str | None = None
        self.planning = self.planning_cpu = 0.0  # wall and CPU seconds computing motions (IK, paths), not stepping

    def fist(self) -> None:
        """Close the empty hand into a paddle (for pushing)."""
        close_gripper(self.arm, FIST_FORCE, on_step=self.watch)

    def run(self, primitive, step) -> None:
        """Run one bound primitive with its GroundedStep ``step``."""
        if primitive.name == "move":
            self.move(primitive, step)
        elif primitive.name == "grasp":
            self.grasp(primitive.object)
        elif primitive.name == "release":
            open_gripper(self.arm, on_step=self.watch)
            self.held = None
        else:
            raise SimulationError(f"{primitive.text}: the executor runs move, grasp and release, not "
                                  f"{primitive.name!r}")

    def move(self, primitive, step) -> None:
        """move(object, T) as the module docstring says."""
        direction = primitive.transform.direction if primitive.transform is not None else "object"
        if self.side and direction == "push":
            self.straight(tcp_pose(self.arm)[0] + np.array(step.translation), CONTACT_SPEED)
            return
        target = np.array(step.target) + self.moved(primitive.object)
        if primitive.object == self.main:
            target[2] += self.plan.raised  # the pads above a flat main's bottom (sim.execution.hand.grasp_raise)
        if self.side and direction == "object":
            self.guarded(target, lambda: hand_touches(self.arm, self.body(primitive.object)),
                         f"{primitive.text}: the hand reached the centre of {primitive.object} without touching it")
            return
        carrying = self.held is not None and primitive.object != self.held
        self.go(target)
        if carrying:
            self.place(primitive.object)
        elif self.held is not None:
            self.check_held(primitive.text)

    def grasp(self, name: str) -> None:
        """Close the fingers on ``name`` with the force its mass needs (``grasp_force``, the pads' friction assumed);
        Failure if they close on nothing or the force is beyond the fingers."""
        body = self.body(name)
        mass = p.getDynamicsInfo(body, -1, physicsClientId=self.world.client)[0] or self._scene_mass(name)
        force = grasp_force(mass)
        if force > self.arm.finger_effort:
            raise Failure(f"grasp({name}): {mass:g} kg needs {force:.0f} N per finger, more than the fingers' "
                          f"{self.arm.finger_effort:g} N")
        close_gripper(self.arm, force, on_step=self.watch)
        if not hand_touches(self.arm, body):
            raise Failure(f"grasp({name}): the fingers closed without touching {name}")
        self.held = name

    def check_held(self, text: str) -> None:
        """Failure unless the held main is in the hand and off its support (after the lift)."""
        body = self.body(self.held)
        if not hand_touches(self.arm, body):
            raise Failure(f"the grasp slipped: {self.held} is no longer in the hand after {text}")
        if self.support is not None and p.getClosestPoints(body, self.body(self.support), 0.001,
                                                           physicsClientId=self.world.client):
            raise Failure(f"the grasp slipped: {self.held} did not leave {self.support} in {text}")

    def go(self, target: np.ndarray) -> None:
        """To ``target`` with the plan's rotation: a transit if it is far, else a straight segment."""
        if np.linalg.norm(target - tcp_pose(self.arm)[0]) > TRANSIT_DISTANCE:
            self.transit(target)
        else:
            self.straight(target, SPEED)

    def transit(self, target: np.ndarray) -> None:
        """To ``target`` along a collision-free joint path (see the module docstring); the held object moves with the
        hand."""
        held = () if self.held is None else (self.body(self.held),)
        scene = collision_scene(self.arm, None, held)  # every other body is an obstacle
        if self.timed(first_collision, scene, configuration(self.arm)) is not None:  # too close to plan from
            self.straight(tcp_pose(self.arm)[0] + PRE_LIFT * UP, SPEED)
        path, lift = self.timed(self.transit_path, scene, target, held)
        follow_path(self.arm, path, speed=SPEED if held else TRANSIT_SPEED, on_step=self.watch)
        if lift:
            self.straight(target, SPEED)

    def transit_path(self, scene, target: np.ndarray, held: tuple[int, ...]) -> tuple[np.ndarray, float]:
        """The joint path (N, 7) of a transit to ``target`` (or to ``lift`` metres above it, the second value) with
        ``held`` in the hand, keeping ``scene``'s clearance."""
        goals = []
        for lift in (0.0, PRE_LIFT):
            try:
                goals.append((lift, self.nearest_ik(target + lift * UP)))
            except SimulationError:
                continue
        if not goals:
            raise SimulationError(f"the pose at {np.round(target, 3).tolist()} m is out of reach")
        lift, goal = next(((lift, q) for lift, q in goals if first_collision(scene, q) is None), goals[0])
        line = densify([configuration(self.arm), goal], LINE_STEP)
        if all(first_collision(scene, q) is None for q in line):
            return line[[0, -1]], lift
        return plan_joint_path(self.arm, goal, held=held, time_limit=PLANNING_TIME, seed=self.plan.seed), lift

    def timed(self, compute: Callable, *args, **options):
        """``compute(*args, **options)``, its wall and CPU seconds added to ``planning`` and ``planning_cpu``."""
        start, cpu = time.perf_counter(), time.process_time()
        try:
            return compute(*args, **options)
        finally:
            self.planning += time.perf_counter() - start
            self.planning_cpu += time.process_time() - cpu

    def nearest_ik(self, position: np.ndarray) -> np.ndarray:
        """Joint positions that put the TCP at ``position`` with the plan's rotation: of the IK solutions started at
        the current configuration and at READY with A7 at each of IK_WRIST_TURNS, the one the arm reaches soonest
        (the largest joint change over its velocity limit); SimulationError if none reaches it."""
        here = configuration(self.arm)
        starts = [here, *(np.add(READY, (0, 0, 0, 0, 0, 0, turn)) for turn in IK_WRIST_TURNS)]
        found = []
        for start in starts:
            try:
                found.append(solve_ik(self.arm, position, self.rotation, start=start, restarts=0))
            except SimulationError:
                continue
        if not found:
            return solve_ik(self.arm, position, self.rotation, start=here, seed=self.plan.seed)
        return min(found, key=lambda q: float(np.max(np.abs(q - here) / np.array(self.arm.velocity))))

    def straight(self, target: np.ndarray, speed: float) -> None:
        """The TCP along a straight line to ``target`` with the plan's rotation."""
        path = self.timed(cartesian_path, self.arm, target, self.rotation)
        follow_path(self.arm, path, speed=speed, on_step=self.watch)

    def guarded(self, target: np.ndarray, condition: Callable[[], bool], miss: str) -> None:
        """Straight towards ``target`` until ``condition()`` holds, then stop and settle; Failure(``miss``) if it
        never does."""
        self.watch.until = condition
        try:
            self.straight(target, CONTACT_SPEED)
            reached = False
        except Reached:
            reached = True
        finally:
            self.watch.until = None
        if not reached:
            raise Failure(miss)
        self.hold()

    def place(self, name: str) -> None:
        """Lower the held main straight down until it touches ``name`` (a gap of PLACE_GAP)."""
        main, other = self.body(self.held), self.body(name)
        for _ in range(PLACE_TRIES):
            points = p.getClosestPoints(main, other, TRANSIT_DISTANCE, physicsClientId=self.world.client)
            if not points:
                return
            gap = min(point[8] for point in points)
            if gap <= 2 * PLACE_GAP:
                return
            self.straight(tcp_pose(self.arm)[0] - (gap - PLACE_GAP) * UP, CONTACT_SPEED)

    def hold(self) -> None:
        """Hold the arm where it is and let it settle."""
        command_joints(self.arm, configuration(self.arm))
        for _ in range(SETTLE_STEPS):
            step_simulation(self.arm, self.watch)

    def moved(self, name: str) -> np.ndarray:
        """How far (3,, m) the object ``name`` has moved since the grounding."""
        now = p.getBasePositionAndOrientation(self.body(name), physicsClientId=self.world.client)[0]
        return np.subtract(now, self.plan.positions[name])

    def body(self, name: str) -> int:
        return self.world.bodies[name]

    def _scene_mass(self, name: str) -> float:
        return next(obj.mass for obj in self.world.scene.objects if obj.id == name)
