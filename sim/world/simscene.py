"""Simulation scenes: the objects, the table, the camera and the robot's base of a tabletop world, read from JSON and
checked field by field (the format is documented in docs/sim.md).

World frame: metres, z up, the table's top surface at z = 0; quaternions in pybullet's (x, y, z, w) order. What
needs the physics to be checked (objects overlapping at the start) is checked when the scene is built
(``sim.world.build.build_world``).
"""

from __future__ import annotations

import math
import reprlib
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from reasoner.errors import SceneError, SimulationError
from reasoner.inputs import input_file, read_json, shown
from reasoner.scene import HAND_ID, NOT_NAME, NOT_TEXT, categories_from_json, facts_from_json, facts_to_json
from reasoner.vocabulary import NAME_PATTERN, NAME_RULE

#: The id of the table, which every scene has and no object may take.
TABLE_ID = "table"
#: The lengths of ``size`` for each shape, in metres (a mesh's are the scale from mesh units to metres).
SIZE_FIELDS = {"box": ("x", "y", "z"), "sphere": ("diameter",), "cylinder": ("diameter", "height"),
               "mesh": ("x scale", "y scale", "z scale")}
#: The mesh files read: Wavefront OBJ, whose vertices ("v x y z") and faces ("f ...") are checked before pybullet
#: reads them (pybullet reports a file it cannot read on standard output, not as an error).
MESH_SUFFIXES = (".obj",)
#: How far a quaternion's norm may be from 1 (one written to 4 decimals is within 2e-4); it is then normalised.
QUATERNION_TOLERANCE = 1e-3

SCENE_FIELDS = {"name", "comment", "table", "camera", "robot", "objects"}
OBJECT_FIELDS = {"id", "label", "shape", "size", "pose", "colour", "mass", "friction", "fixed", "mesh", "comment",
                 "category", "facts"}
OBJECT_REQUIRED = ("id", "shape", "size", "pose", "mass")
POSE_FIELDS = {"position", "orientation"}
TABLE_FIELDS = {"size", "centre", "colour", "friction", "comment"}
CAMERA_FIELDS = {"position", "target", "up", "comment"}
ROBOT_FIELDS = {"base", "comment"}


@dataclass(frozen=True)
class Pose:
    """A rigid pose in the world frame: ``position`` (x, y, z) in metres, ``orientation`` a unit quaternion
    (x, y, z, w)."""

    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class SimObject:
    """One rigid object: ``shape`` box, sphere, cylinder (axis along its own z) or mesh; ``size`` per SIZE_FIELDS in
    metres; ``pose`` of its centre (a mesh's origin) in the world frame; ``mass`` kg; ``colour`` RGB 0-1; ``mesh``
    the absolute path of a mesh file."""

    id: str
    shape: str
    size: tuple[float, ...]
    pose: Pose
    mass: float
    label: str | None = None
    colour: tuple[float, float, float] = (0.6, 0.6, 0.6)
    friction: float = 0.5
    fixed: bool = False
    mesh: str | None = None
    comment: str | None = None
    categories: tuple[str, ...] = ()
    facts: tuple = ()  # reasoner.scene.Fact values


@dataclass(frozen=True)
class Table:
    """The table: a fixed box of ``size`` (x, y, thickness) metres whose top face is z = 0, centred at ``centre``
    (x, y) in the world frame."""

    size: tuple[float, float, float] = (1.6, 1.0, 0.05)
    centre: tuple[float, float] = (-0.3, 0.0)
    colour: tuple[float, float, float] = (0.62, 0.5, 0.38)
    friction: float = 0.5
    comment: str | None = None


@dataclass(frozen=True)
class CameraView:
    """Where the camera is (``position``, world frame, metres) and the point it looks at (``target``); ``up`` is the
    world direction that appears up in the image."""

    position: tuple[float, float, float] = (0.68, -0.26, 0.76)
    target: tuple[float, float, float] = (0.0, 0.0, 0.05)
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    comment: str | None = None


@dataclass(frozen=True)
class Robot:
    """The robot (a KUKA LWR 4+ on its base plate, built by sim.robot): ``base`` is the pose of its base in the world
    frame, standing on the table."""

    base: Pose = Pose((-0.6, 0.0, 0.0))
    comment: str | None = None


@dataclass(frozen=True)
class SimScene:
    """A checked simulation scene: its objects (ids unique, none ``table`` or ``hand``), the table, the camera and
    the pose of the robot's base (world frame)."""

    name: str
    objects: tuple[SimObject, ...]
    table: Table = Table()
    camera: CameraView = CameraView()
    robot: Robot = Robot()
    comment: str | None = None


# ------------------------------------------------------------------------------------------------ reading


def read_sim_scene(path: str | Path) -> SimScene:
    """Read and check the simulation scene file at ``path`` (JSON; mesh paths relative to it); raise SimulationError
    naming the first problem."""
    path = input_file(path, "simulation scene file", SimulationError)
    return sim_scene_from_dict(read_json(path, "valid JSON", SimulationError), str(path), path.parent, path.stem)


def sim_scene_from_dict(data, source: str = "simulation scene", base: str | Path = ".",
                        default_name: str = "scene") -> SimScene:
    """The SimScene of the JSON form ``data`` (already parsed), every field checked; mesh files are looked up
    relative to the directory ``base``. Raise SimulationError naming the problem, prefixed by ``source``."""
    if not isinstance(data, dict):
        raise SimulationError(f"{source}: a simulation scene must be a JSON object, got {_json_type(data)}")
    _check_fields(data, SCENE_FIELDS, ("objects",), f"{source}: the scene")
    name = _text(data.get("name", default_name), f"{source}: 'name'", NOT_NAME)
    comment = _optional_text(data, "comment", f"{source}: the scene")
    table = _table(data["table"], f"{source}: 'table'") if "table" in data else Table()
    camera = _camera(data["camera"], f"{source}: 'camera'") if "camera" in data else CameraView()
    robot = _robot(data["robot"], f"{source}: 'robot'") if "robot" in data else Robot()
    _check_on_table(robot.base, table, source)
    items = data["objects"]
    if not isinstance(items, list) or not items:
        raise SimulationError(f"{source}: 'objects' must be a non-empty list of objects")
    objects = tuple(_object(item, index, source, Path(base)) for index, item in enumerate(items))
    duplicates = [i for i, count in Counter(obj.id for obj in objects).items() if count > 1]
    if duplicates:
        raise SimulationError(f"{source}: object id {duplicates[0]!r} is given twice")
    return SimScene(name, objects, table, camera, robot, comment)


def _object(item, index: int, source: str, base: Path) -> SimObject:
    """One checked object of the scene's ``objects`` list."""
    if not isinstance(item, dict):
        raise SimulationError(f"{source}: object {index + 1} is not a JSON object, got {_json_type(item)}")
    identifier = item.get("id")
    where = f"{source}: object {reprlib.repr(identifier) if 'id' in item else index + 1}"
    _check_fields(item, OBJECT_FIELDS, OBJECT_REQUIRED, where)
    if not isinstance(identifier, str) or not NAME_PATTERN.match(identifier):
        raise SimulationError(f"{where}: the id is not a valid object id ({NAME_RULE})")
    if identifier in (TABLE_ID, HAND_ID):
        raise SimulationError(f"{where}: the id {identifier!r} is kept for the "
                              f"{'table' if identifier == TABLE_ID else 'robot hand'}; rename the object")
    shape = item["shape"]
    if not isinstance(shape, str) or shape not in SIZE_FIELDS:
        raise SimulationError(f"{where}: unknown shape {reprlib.repr(shape)} (shapes: {', '.join(SIZE_FIELDS)})")
    lengths = SIZE_FIELDS[shape]
    unit = "metres per mesh unit" if shape == "mesh" else "in metres"
    size = _vector(item["size"], len(lengths), f"{where}: 'size' of a {shape} ([{', '.join(lengths)}] {unit})")
    if min(size) <= 0:
        raise SimulationError(f"{where}: 'size' must be positive ({unit}), got {list(size)}")
    mesh = None
    if shape == "mesh":
        if "mesh" not in item:
            raise SimulationError(f"{where}: a mesh object needs 'mesh', the mesh file (relative to the scene file)")
        mesh = _mesh_file(item["mesh"], base, where)
    elif "mesh" in item:
        raise SimulationError(f"{where}: 'mesh' is for shape \"mesh\", not {shape!r}")
    return SimObject(
        id=identifier, shape=shape, size=size, pose=_pose(item["pose"], f"{where}: 'pose'"),
        mass=_positive(item["mass"], f"{where}: 'mass' (kg)"),
        label=_optional_text(item, "label", where),
        colour=_colour(item["colour"], where) if "colour" in item else SimObject.colour,
        friction=_friction(item["friction"], where) if "friction" in item else SimObject.friction,
        fixed=_flag(item.get("fixed", False), f"{where}: 'fixed'"), mesh=mesh,
        comment=_optional_text(item, "comment", where), **_knowledge(item, where))


def _knowledge(item: dict, where: str) -> dict:
    """An object's knowledge, ``category`` and ``facts`` as the reasoner's scene format has them (checked against
    the ontology when an analysis reads them)."""
    try:
        return {"categories": categories_from_json(item["category"], where) if "category" in item else (),
                "facts": facts_from_json(item["facts"], where) if "facts" in item else ()}
    except SceneError as error:
        raise SimulationError(str(error)) from None


def _table(item, where: str) -> Table:
    _check_fields(item, TABLE_FIELDS, (), where)
    default = Table()
    size = _vector(item["size"], 3, f"{where}: 'size' ([x, y, thickness] in metres)") if "size" in item \
        else default.size
    if min(size) <= 0:
        raise SimulationError(f"{where}: 'size' must be positive lengths in metres, got {list(size)}")
    return Table(size=size,
                 centre=_vector(item["centre"], 2, f"{where}: 'centre' ([x, y] in metres)") if "centre" in item
                 else default.centre,
                 colour=_colour(item["colour"], where) if "colour" in item else default.colour,
                 friction=_friction(item["friction"], where) if "friction" in item else default.friction,
                 comment=_optional_text(item, "comment", where))


def _camera(item, where: str) -> CameraView:
    _check_fields(item, CAMERA_FIELDS, ("position", "target"), where)
    position = _vector(item["position"], 3, f"{where}: 'position' ([x, y, z] in metres)")
    target = _vector(item["target"], 3, f"{where}: 'target' ([x, y, z] in metres)")
    up = _vector(item["up"], 3, f"{where}: 'up' ([x, y, z])") if "up" in item else CameraView.up
    forward = [t - p for t, p in zip(target, position)]
    length = math.hypot(*forward)
    if length < 1e-6:
        raise SimulationError(f"{where}: 'target' is the camera's own position; the camera must look somewhere")
    cross = (forward[1] * up[2] - forward[2] * up[1], forward[2] * up[0] - forward[0] * up[2],
             forward[0] * up[1] - forward[1] * up[0])
    if math.hypot(*cross) < 1e-6 * length * max(math.hypot(*up), 1e-300):
        raise SimulationError(f"{where}: the camera looks along its 'up' direction {list(up)}, so the image has no "
                              "up; give another 'up'")
    return CameraView(position, target, up, _optional_text(item, "comment", where))


def _robot(item, where: str) -> Robot:
    _check_fields(item, ROBOT_FIELDS, ("base",), where)
    return Robot(_pose(item["base"], f"{where}: 'base'"), _optional_text(item, "comment", where))


def _check_on_table(robot: Pose, table: Table, source: str) -> None:
    """Raise SimulationError unless the robot's base stands over the table's top face."""
    (x, y, _), (cx, cy), (sx, sy, _) = robot.position, table.centre, table.size
    if abs(x - cx) > sx / 2 or abs(y - cy) > sy / 2:
        raise SimulationError(f"{source}: the robot's base ({x:g}, {y:g}) is not over the table, which spans x "
                              f"{cx - sx / 2:g} to {cx + sx / 2:g}, y {cy - sy / 2:g} to {cy + sy / 2:g} m")


def _pose(item, where: str) -> Pose:
    """The pose ``item``: position, and orientation (default identity) normalised."""
    _check_fields(item, POSE_FIELDS, ("position",), where)
    position = _vector(item["position"], 3, f"{where}: 'position' ([x, y, z] in metres)")
    if "orientation" not in item:
        return Pose(position)
    quaternion = _vector(item["orientation"], 4, f"{where}: 'orientation' (a quaternion [x, y, z, w])")
    norm = math.sqrt(sum(q * q for q in quaternion))
    if abs(norm - 1) > QUATERNION_TOLERANCE:
        raise SimulationError(f"{where}: 'orientation' must be a unit quaternion [x, y, z, w], got "
                              f"{list(quaternion)} of norm {norm:.4g}")
    return Pose(position, tuple(q / norm for q in quaternion))


def _mesh_file(value, base: Path, where: str) -> str:
    """The absolute path of the mesh file ``value`` names relative to ``base``: an OBJ file with at least four
    vertices of three finite numbers each, and a face."""
    if not isinstance(value, str):
        raise SimulationError(f"{where}: 'mesh' must be a file name, got {_json_type(value)}")
    try:
        path = input_file(base / value, "mesh file", SimulationError)
    except SimulationError as error:
        raise SimulationError(f"{where}: {error}") from None
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise SimulationError(f"{where}: {shown(value)}: not a Wavefront OBJ file (.obj), the mesh format read")
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as error:
        raise SimulationError(f"{where}: {shown(path)}: cannot be read ({error.strerror or error})") from None
    vertices = faces = 0
    for number, line in enumerate(lines, 1):
        words = line.split()
        if words[:1] == ["v"]:
            try:
                if len(words) < 4 or not all(math.isfinite(float(w)) for w in words[1:4]):
                    raise ValueError
            except ValueError:
                raise SimulationError(f"{where}: {shown(path)}, line {number}: a vertex must be 'v x y z' with "
                                      "finite numbers") from None
            vertices += 1
        faces += words[:1] == ["f"]
    if vertices < 4 or not faces:
        raise SimulationError(f"{where}: {shown(path)}: not a mesh ({vertices} vertices, {faces} faces; a solid "
                              "needs at least 4 vertices and a face)")
    return str(path.resolve())


def _check_fields(item, allowed: set[str], required: tuple[str, ...], where: str) -> None:
    if not isinstance(item, dict):
        raise SimulationError(f"{where} must be a JSON object, got {_json_type(item)}")
    unknown = sorted(set(item) - allowed, key=str)
    if unknown:
        raise SimulationError(f"{where} has the unknown field {shown(unknown[0])!r} (fields: "
                              f"{', '.join(sorted(allowed))})")
    missing = [key for key in required if key not in item]
    if missing:
        raise SimulationError(f"{where} has no {missing[0]!r}")


def _number(value, what: str) -> float:
    """``value`` as a finite float; JSON true and false are no numbers."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SimulationError(f"{what} must be a finite number, got {reprlib.repr(value)}")
    return float(value)


def _vector(value, count: int, what: str) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != count:
        raise SimulationError(f"{what} must be a list of {count} number{'s' * (count > 1)}, got "
                              f"{reprlib.repr(value)}")
    return tuple(_number(v, what) for v in value)


def _positive(value, what: str) -> float:
    number = _number(value, what)
    if number <= 0:
        raise SimulationError(f"{what} must be positive, got {number:g}")
    return number


def _friction(value, where: str) -> float:
    number = _number(value, f"{where}: 'friction'")
    if number < 0:
        raise SimulationError(f"{where}: 'friction' (Coulomb coefficient) must not be negative, got {number:g}")
    return number


def _colour(value, where: str) -> tuple[float, float, float]:
    colour = _vector(value, 3, f"{where}: 'colour' ([red, green, blue], 0 to 1)")
    if not all(0 <= c <= 1 for c in colour):
        raise SimulationError(f"{where}: 'colour' must be red, green, blue from 0 to 1, got {list(colour)}")
    return colour


def _flag(value, what: str) -> bool:
    if not isinstance(value, bool):
        raise SimulationError(f"{what} must be true or false, got {reprlib.repr(value)}")
    return value


def _optional_text(item: dict, key: str, where: str) -> str | None:
    return _text(item[key], f"{where}: {key!r}", NOT_TEXT) if key in item else None


def _text(value, what: str, forbidden) -> str:
    """``value`` if it is a string free of ``forbidden`` characters (the reasoner's NOT_TEXT or NOT_NAME)."""
    if not isinstance(value, str):
        raise SimulationError(f"{what} must be a string, got {_json_type(value)}")
    found = forbidden.search(value)
    if found:
        raise SimulationError(f"{what} holds the character {found.group()!r}, which a scene cannot hold")
    return value


def _json_type(value) -> str:
    """The JSON name of a parsed value's type (object, list, string, number, true/false, null)."""
    names = {dict: "an object", list: "a list", str: "a string", bool: "true or false", type(None): "null"}
    return names.get(type(value), "a number" if isinstance(value, (int, float)) else type(value).__name__)


# ------------------------------------------------------------------------------------------------ writing


def sim_scene_to_dict(scene: SimScene) -> dict:
    """The JSON form of ``scene`` (every field written out; mesh paths absolute), which sim_scene_from_dict reads
    back to an equal SimScene."""
    def pose(p: Pose) -> dict:
        return {"position": list(p.position), "orientation": list(p.orientation)}

    def comment(value) -> dict:
        return {} if value is None else {"comment": value}

    objects = []
    for obj in scene.objects:
        item = {"id": obj.id, **({} if obj.label is None else {"label": obj.label}), "shape": obj.shape,
                "size": list(obj.size), "pose": pose(obj.pose), "colour": list(obj.colour), "mass": obj.mass,
                "friction": obj.friction, "fixed": obj.fixed, **({} if obj.mesh is None else {"mesh": obj.mesh}),
                **comment(obj.comment), **({"category": list(obj.categories)} if obj.categories else {}),
                **({"facts": facts_to_json(obj.facts)} if obj.facts else {})}
        objects.append(item)
    table = scene.table
    camera = scene.camera
    return {"name": scene.name, **comment(scene.comment),
            "table": {"size": list(table.size), "centre": list(table.centre), "colour": list(table.colour),
                      "friction": table.friction, **comment(table.comment)},
            "camera": {"position": list(camera.position), "target": list(camera.target), "up": list(camera.up),
                       **comment(camera.comment)},
            "robot": {"base": pose(scene.robot.base), **comment(scene.robot.comment)},
            "objects": objects}
