"""Preparing an execution before any motion: the scene graph and clouds from one of two sources, the reasoner's
verdict on the action, the entry to execute, its primitives grounded in the clouds, and the hand's rotation, checked
to reach every grounded pose.

Sources (``clouds``): ``"simulator"`` reads the contact graph of the settled simulation (``sim.world.contact_graph``)
and samples the objects' own shapes (``sim.execution.clouds``); ``"camera"`` renders the scene's Kinect frame with
the robot filtered out of the depth (its pixels, which the simulator's mask names, set to no measurement, as a
robot's self-filter does), writes it and runs ``afford perceive``'s pipeline on the files
(``geometry.perception.pipeline.perceive_file``, object ids from the labels): the perceived scene graph and clouds.
World frame, metres, everywhere.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pybullet as p

from geometry.directions.grounding import ground_primitives
from reasoner.analysis import analyse
from reasoner.errors import CloudError, SceneError, SimulationError
from reasoner.grounding import GroundedStep
from reasoner.knowledge import KnowledgeBase
from reasoner.model import ActionDefinition
from reasoner.results import ActionVerdict, Analysis
from reasoner.scene import Scene, make_scene, scene_from_dict
from reasoner.vocabulary import PERMITTED
from sim.camera import Frame, camera_pose, frame_files, render_frame, write_frame
from sim.robot.arm import READY, Arm, pose_distance, solve_ik, tcp_pose
from sim.robot.motion import collision_scene, first_collision
from sim.world.contacts import contact_graph
from sim.world.simscene import TABLE_ID, SimScene

from .clouds import simulator_clouds
from .hand import above_rotations, grasp_raise, side_rotations

SOURCES = ("simulator", "camera")
#: Clearance (m) the open hand must keep from everything but the main object at the poses that reach it.
REACH_CLEARANCE = 0.003


class ActionRefused(SimulationError):
    """An action the reasoner does not permit for the selection (denied, or needing knowledge): refused before any
    motion; ``reasons`` holds the reasoner's reasons."""

    def __init__(self, message: str, reasons: tuple[str, ...]):
        super().__init__(message)
        self.reasons = reasons


@dataclass(frozen=True)
class World:
    """A loaded simulation: the pybullet ``client``, the SimScene, its ``bodies`` ({object id: body id}, the table
    first) and the ``arm`` (the scene's robot) at READY."""

    client: int
    scene: SimScene
    bodies: dict
    arm: Arm
    gui: bool = False


@dataclass(frozen=True)
class Plan:
    """An execution prepared: the ``action``, the ``entry`` (its permitted binding) chosen with a ``choice`` note
    (None when it was the only one), the ``source`` of the ``scene_graph`` and clouds, the ``grounded`` primitives
    (one GroundedStep each), the hand ``rotation`` (3, 3) for the whole action, every body's ``positions`` at the
    grounding (for tracking), the ``frame`` the camera source perceived, the seconds each stage took, and how far
    (m) every move to the main is ``raised`` so that the pads keep above a flat object's bottom (``grasp_raise``)."""

    action: ActionDefinition
    entry: ActionVerdict
    choice: str | None
    source: str
    scene_graph: Scene
    analysis: Analysis
    grounded: tuple[GroundedStep, ...]
    rotation: tuple[tuple[float, float, float], ...]
    positions: dict
    frame: Frame | None
    timings: dict
    seed: int = 0
    raised: float = 0.0


def prepare(world: World, kb: KnowledgeBase, action: str, main: str, primary: str | None = None,
            secondary: str | None = None, clouds: str = "simulator", seed: int = 0) -> Plan:
    """Everything an execution of ``action`` on ``main`` needs, before any motion. SimulationError for an action the
    ontology lacks, an object the scene lacks, a source not in SOURCES, an entry that cannot be grounded or a
    grounded pose out of the arm's reach (named); ActionRefused when the reasoner permits no binding."""
    definition = check_request(world.scene, kb, action, main, primary, secondary, clouds)
    timings: dict[str, float] = {}
    start = time.perf_counter()
    graph, object_clouds, frame = (camera_source(world, seed) if clouds == "camera" else simulator_source(world, seed))
    timings["perception" if clouds == "camera" else "sampling"] = time.perf_counter() - start
    start = time.perf_counter()
    analysis = analyse(kb, graph, main, primary, secondary)
    entry, choice = _permitted_entry(analysis, action, main)
    timings["reasoning"] = time.perf_counter() - start
    start = time.perf_counter()
    try:
        grounded = ground_primitives(entry.primitives, object_clouds, approach=definition.approach, seed=seed,
                                     preferred=_preferred(world, definition.approach))
    except CloudError as error:
        raise SimulationError(f"{action} of {main!r} cannot be grounded in the {clouds}'s clouds: {error}") from None
    timings["grounding"] = time.perf_counter() - start
    start = time.perf_counter()
    rotation = hand_rotation(world, definition, entry, grounded, seed)
    raised = _grasp_raise(definition, entry, grounded, rotation, object_clouds)
    timings["reach"] = time.perf_counter() - start
    positions = {name: p.getBasePositionAndOrientation(body, physicsClientId=world.client)[0]
                 for name, body in world.bodies.items()}
    return Plan(definition, entry, choice, clouds, graph, analysis, grounded,
                tuple(tuple(float(v) for v in row) for row in rotation), positions, frame, timings, seed, raised)


def _grasp_raise(action: ActionDefinition, entry: ActionVerdict, grounded: tuple[GroundedStep, ...],
                 rotation: np.ndarray, clouds: dict) -> float:
    """How far the moves to the main are raised for its grasp (``sim.execution.hand.grasp_raise``, the main's
    bottom from its cloud); zero for an action that grasps nothing or comes from the side."""
    main = entry.bindings["main"]
    if action.approach == "side" or main not in clouds or not any(p.name == "grasp" for p in entry.primitives):
        return 0.0
    at_main = [step for primitive, step in zip(entry.primitives, grounded)
               if primitive.object == main and step.target is not None
               and (primitive.transform is None or primitive.transform.direction == "object")]
    if not at_main:
        return 0.0
    return grasp_raise(rotation, at_main[0].target, float(np.asarray(clouds[main])[:, 2].min()))


def _preferred(world: World, approach: str) -> np.ndarray:
    """The hand's preferred approach direction (world frame): straight up from above; from the side, against the
    robot base's forward axis (its x), so that the arm pushes away from itself where the scene lets it."""
    if approach != "side":
        return np.array([0.0, 0.0, 1.0])
    forward = np.array(p.getMatrixFromQuaternion(world.scene.robot.base.orientation)).reshape(3, 3)[:, 0]
    return -forward


def simulator_source(world: World, seed: int) -> tuple[Scene, dict, None]:
    """The settled simulation's contact graph (the reasoner's Scene) and its objects' sampled shapes."""
    labels = {obj.id: obj.label for obj in world.scene.objects}
    graph = scene_from_dict(contact_graph(world.client, world.bodies, world.scene.name, labels))
    return with_knowledge(graph, world.scene), simulator_clouds(world.client, world.bodies, seed), None


def with_knowledge(graph: Scene, scene: SimScene) -> Scene:
    """The scene graph with the object knowledge the simulation scene states (its objects' categories and facts), as
    a robot's object recognition would add it to what it sees; an object the graph lacks gets none."""
    stated = {obj.id: obj for obj in scene.objects if obj.categories or obj.facts}
    if not stated:
        return graph
    objects = [replace(obj, categories=stated[obj.id].categories, facts=stated[obj.id].facts) if obj.id in stated
               else obj for obj in graph.objects]
    try:
        return make_scene(graph.name, objects, graph.touching, graph.comment, graph.clouds, f"scene {graph.name!r}")
    except SceneError as error:  # a fact naming an object perception did not find
        raise SimulationError(f"the object knowledge of the simulation scene does not fit its scene graph: {error}"
                              ) from None


def camera_source(world: World, seed: int) -> tuple[Scene, dict, Frame]:
    """The scene graph and clouds perceived from the scene camera's frame (noise seeded with ``seed``), the robot
    filtered out; the frame is written to a temporary folder and perceived from there."""
    from geometry.perception.pipeline import perceive_file

    frame = robot_filtered(camera_frame(world, seed))
    with tempfile.TemporaryDirectory(prefix="afford-execute-") as folder:
        files = frame_files(Path(folder) / "frame")
        write_frame(frame, files)
        try:
            perception, _ = perceive_file(files["depth"], frame.pose, files["labels"], files["label_names"],
                                          files["intrinsics"], files["colour"])
        except CloudError as error:
            raise SimulationError(f"the camera's frame cannot be perceived: {error}") from None
    return with_knowledge(replace(perception.scene, name=world.scene.name), world.scene), perception.clouds, frame


def camera_frame(world: World, seed: int | None = 0) -> Frame:
    """The scene camera's frame of the world now, the robot drawn (depth noise seeded with ``seed``)."""
    return render_frame(world.client, camera_pose(world.scene.camera), world.bodies, seed=seed)


def robot_filtered(frame: Frame) -> Frame:
    """``frame`` with no depth where its pixels show no object of the scene (the robot): a robot's self-filter."""
    return replace(frame, depth=np.where(frame.labels < 0, 0.0, frame.depth))


def hand_rotation(world: World, action: ActionDefinition, entry: ActionVerdict, grounded: tuple[GroundedStep, ...],
                  seed: int = 0) -> np.ndarray:
    """The hand's rotation (3, 3) for the whole action (``sim.execution.hand``). Of the candidates for the first
    move's grounded rotation, nearest first to the hand's rotation at READY: the first that reaches every move's
    grounded target (IK from READY) with the open hand clear of everything but the main where it comes to the main,
    else the first that reaches them all. SimulationError naming a move whose pose no candidate reaches."""
    moves = [(primitive, step) for primitive, step in zip(entry.primitives, grounded) if step.target is not None]
    if not moves:
        raise SimulationError(f"{action.id} has no move to ground the hand's rotation in")
    first = moves[0][1]
    candidates = side_rotations(first.approach) if action.approach == "side" else above_rotations(first.rotation)
    ready = tcp_pose(world.arm)[1]
    reachable, misses = [], []
    for rotation in sorted(candidates, key=lambda r: pose_distance((0, 0, 0), r, (0, 0, 0), ready)[1]):
        try:
            solutions = [(primitive, solve_ik(world.arm, step.target, rotation, start=READY, seed=seed))
                         for primitive, step in moves]
        except SimulationError as error:
            misses.append(str(error))
            continue
        if action.approach == "side" or _open_hand_clear(world, entry, solutions):
            return rotation
        reachable.append(rotation)
    if reachable:
        return reachable[0]
    for primitive, step in moves:  # name the first move that no candidate reaches
        if not any(_reaches(world, step.target, rotation, seed) for rotation in candidates):
            raise SimulationError(f"{primitive.text} at ({', '.join(f'{v:.3f}' for v in step.target)}) m is out of "
                                  f"the arm's reach for every hand rotation tried ({misses[0]})")
    raise SimulationError(f"no hand rotation reaches every grounded pose of {action.id} ({misses[0]})")


def _open_hand_clear(world: World, entry: ActionVerdict, solutions) -> bool:
    """Whether the open hand keeps REACH_CLEARANCE from every body but the main at the configurations of
    ``solutions`` ((primitive, joint positions)) that come to the main (moves to it or to its approach side)."""
    main = world.bodies[entry.bindings["main"]]
    scene = collision_scene(world.arm, [body for body in world.bodies.values() if body != main],
                            clearance=REACH_CLEARANCE)
    return all(first_collision(scene, q) is None for primitive, q in solutions
               if primitive.object == entry.bindings["main"] and primitive.transform is not None
               and primitive.transform.direction in ("object", "approach"))


def _reaches(world: World, position, rotation: np.ndarray, seed: int) -> bool:
    try:
        solve_ik(world.arm, position, rotation, start=READY, seed=seed)
    except SimulationError:
        return False
    return True


def check_request(scene, kb: KnowledgeBase, action: str, main: str, primary: str | None, secondary: str | None,
                  clouds: str) -> ActionDefinition:
    """The action ``action`` of ``kb``; SimulationError for an action the ontology lacks, a main, primary or
    secondary that is no object of the simulation ``scene`` (a SimScene), or a source not in SOURCES."""
    try:
        definition = kb.action(action)
    except KeyError:
        raise SimulationError(f"the ontology has no action {action!r} (actions: {', '.join(a.id for a in kb.actions)})"
                              ) from None
    ids = [TABLE_ID, *(obj.id for obj in scene.objects)]
    for role, name in (("main", main), ("primary", primary), ("secondary", secondary)):
        if name is not None and name not in ids:
            raise SimulationError(f"the {role} {name!r} is not an object of the simulation scene {scene.name!r} "
                                  f"(objects: {', '.join(ids)})")
    if clouds not in SOURCES:
        raise SimulationError(f"unknown cloud source {clouds!r} (one of {', '.join(SOURCES)})")
    return definition


def _permitted_entry(analysis: Analysis, action: str, main: str) -> tuple[ActionVerdict, str | None]:
    """The first permitted entry of ``action`` and a note saying it was the first of several; ActionRefused with the
    reasons when none is permitted."""
    entries = analysis.entries(action)
    permitted = [entry for entry in entries if entry.verdict == PERMITTED]
    if not permitted:
        reasons = tuple(dict.fromkeys(reason for entry in entries for reason in entry.reasons))
        verdict = analysis.verdict(action).replace("_", " ")
        raise ActionRefused(f"{action} of {main!r} is refused before any motion: the reasoner says {verdict} "
                            f"({'; '.join(reasons) or 'no reason given'})", reasons)
    if len(permitted) == 1:
        return permitted[0], None
    first = permitted[0].bindings
    varying = [role for role in first if len({entry.bindings.get(role) for entry in permitted}) > 1]
    others = {role: list(dict.fromkeys(entry.bindings.get(role) for entry in permitted[1:]
                                       if entry.bindings.get(role) != first[role])) for role in varying}
    chosen = "; ".join(f"{role} {first[role]} (also permitted: {', '.join(map(str, others[role]))})"
                       for role in varying)
    return permitted[0], f"the first of {len(permitted)} permitted bindings: {chosen}"

