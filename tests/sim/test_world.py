"""Simulation scenes (sim.world): the format's checks, loading into pybullet, the contact graph of the paper's three
scenes after settling, and the seeded random layouts."""

import copy
import json
import math
import time

import pybullet as p
import pytest

from conftest import SCENES
from reasoner.errors import SimulationError
from reasoner.scene import read_scene, scene_from_dict
from sim.world import (build_world, contact_graph, physics_client, read_sim_scene, settle, sim_scene_from_dict,
                       sim_scene_to_dict, touching_pairs)
from sim.world.layouts import SIZES, random_layout

SIM_SCENES = SCENES / "sim"
CUBE_OBJ = "".join(f"v {x} {y} {z}\n" for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)) + \
    "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n"


def _box(identifier="box", position=(0.0, 0.0, 0.05), **fields):
    return {"id": identifier, "shape": "box", "size": [0.1, 0.1, 0.1], "pose": {"position": list(position)},
            "mass": 0.2, **fields}


def _graph(scene):
    """Touching pairs (supports included) and supports {object: support} of a reasoner Scene, the hand left out."""
    return scene.touching, {obj.id: obj.on for obj in scene.objects if not obj.hand}


def _settled_graph(sim_scene):
    with physics_client() as client:
        bodies = build_world(client, sim_scene)
        settle(client, bodies.values())
        return _graph(scene_from_dict(contact_graph(client, bodies, sim_scene.name)))


# ------------------------------------------------------------------------------------------ the format's checks

GOOD = {"name": "two boxes", "objects": [_box("a"), _box("b", (0.0, 0.1, 0.05))]}


def _with(change):
    data = copy.deepcopy(GOOD)
    change(data)
    return data


def _set(path, value):
    def change(data):
        target = data
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
    return change


BAD = [
    ("scene field", _set(["colour"], [1, 0, 0]), "the scene has the unknown field 'colour'"),
    ("object field", _set(["objects", 0, "radius"], 0.1), "object 'a' has the unknown field 'radius'"),
    ("pose field", _set(["objects", 0, "pose", "yaw"], 0.1), "'pose' has the unknown field 'yaw'"),
    ("table field", _set(["table"], {"height": 0.7}), "'table' has the unknown field 'height'"),
    ("robot field", _set(["robot"], {"position": [0, 0, 0]}), "'robot' has the unknown field 'position'"),
    ("missing field", lambda d: d["objects"][0].pop("mass"), "object 'a' has no 'mass'"),
    ("unknown shape", _set(["objects", 0, "shape"], "cone"), "unknown shape 'cone'"),
    ("shape not a name", _set(["objects", 0, "shape"], ["box"]), "unknown shape ['box']"),
    ("negative size", _set(["objects", 0, "size"], [0.1, -0.1, 0.1]), "'size' must be positive"),
    ("zero size", _set(["objects", 0, "size"], [0.1, 0.1, 0]), "'size' must be positive"),
    ("size count", _set(["objects", 0, "size"], [0.1, 0.1]), "'size' of a box ([x, y, z] in metres) must be a list "
                                                             "of 3 numbers"),
    ("sphere size", _set(["objects", 0, "shape"], "sphere"), "'size' of a sphere ([diameter] in metres)"),
    ("size not a number", _set(["objects", 0, "size"], [0.1, "1", 0.1]), "must be a finite number"),
    ("size true", _set(["objects", 0, "size"], [0.1, True, 0.1]), "must be a finite number"),
    ("position NaN", _set(["objects", 0, "pose", "position"], [0, float("nan"), 0]), "must be a finite number"),
    ("missing mesh file", lambda d: d["objects"][0].update(shape="mesh", mesh="nothing.obj", size=[1, 1, 1]),
     "nothing.obj: no such mesh file"),
    ("mesh not obj", lambda d: d["objects"][0].update(shape="mesh", mesh="scene.json", size=[1, 1, 1]),
     "not a Wavefront OBJ file"),
    ("mesh without file", lambda d: d["objects"][0].update(shape="mesh"), "a mesh object needs 'mesh'"),
    ("mesh on a box", _set(["objects", 0, "mesh"], "cube.obj"), "'mesh' is for shape \"mesh\", not 'box'"),
    ("short quaternion", _set(["objects", 0, "pose", "orientation"], [0, 0, 1]), "a quaternion [x, y, z, w]"),
    ("quaternion norm", _set(["objects", 0, "pose", "orientation"], [0, 0, 0.5, 0.5]), "must be a unit quaternion"),
    ("zero quaternion", _set(["objects", 0, "pose", "orientation"], [0, 0, 0, 0]), "must be a unit quaternion"),
    ("bad id", _set(["objects", 0, "id"], "1st box"), "the id is not a valid object id"),
    ("id not a string", _set(["objects", 0, "id"], 3), "the id is not a valid object id"),
    ("id table", _set(["objects", 0, "id"], "table"), "the id 'table' is kept for the table"),
    ("id hand", _set(["objects", 0, "id"], "hand"), "the id 'hand' is kept for the robot hand"),
    ("duplicate ids", _set(["objects", 1, "id"], "a"), "object id 'a' is given twice"),
    ("zero mass", _set(["objects", 0, "mass"], 0), "'mass' (kg) must be positive"),
    ("negative friction", _set(["objects", 0, "friction"], -0.1), "'friction' (Coulomb coefficient) must not be "
                                                                  "negative"),
    ("colour range", _set(["objects", 0, "colour"], [255, 0, 0]), "'colour' must be red, green, blue from 0 to 1"),
    ("fixed not a flag", _set(["objects", 0, "fixed"], 1), "'fixed' must be true or false"),
    ("label not text", _set(["objects", 0, "label"], 3), "'label' must be a string"),
    ("label control character", _set(["objects", 0, "label"], "a\x00b"), "holds the character '\\x00'"),
    ("no objects", _set(["objects"], []), "'objects' must be a non-empty list"),
    ("object not an object", _set(["objects", 0], "box"), "object 1 is not a JSON object"),
    ("table size", _set(["table"], {"size": [1, 1, 0]}), "'table': 'size' must be positive"),
    ("robot off the table", _set(["robot"], {"base": {"position": [3, 0, 0]}}), "the robot's base (3, 0) is not "
                                                                                  "over the table"),
    ("camera at its target", _set(["camera"], {"position": [1, 0, 1], "target": [1, 0, 1]}),
     "'target' is the camera's own position"),
    ("camera looking along up", _set(["camera"], {"position": [0, 0, 1], "target": [0, 0, 0]}),
     "the camera looks along its 'up' direction"),
]


@pytest.mark.parametrize("change, message", [bad[1:] for bad in BAD], ids=[bad[0] for bad in BAD])
def test_bad_scene_is_a_one_line_error_naming_the_problem(tmp_path, change, message):
    (tmp_path / "cube.obj").write_text(CUBE_OBJ)
    (tmp_path / "scene.json").write_text(json.dumps(_with(change)))
    with pytest.raises(SimulationError) as caught:
        read_sim_scene(tmp_path / "scene.json")
    assert message in str(caught.value)
    assert "\n" not in str(caught.value)


def test_bad_files_are_errors(tmp_path):
    with pytest.raises(SimulationError, match="no such simulation scene file"):
        read_sim_scene(tmp_path / "none.json")
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(SimulationError, match="not valid JSON"):
        read_sim_scene(tmp_path / "broken.json")
    (tmp_path / "list.json").write_text("[]")
    with pytest.raises(SimulationError, match="must be a JSON object, got a list"):
        read_sim_scene(tmp_path / "list.json")
    (tmp_path / "cube.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 x\n")
    (tmp_path / "mesh.json").write_text(json.dumps(_with(
        lambda d: d["objects"][0].update(shape="mesh", mesh="cube.obj", size=[1, 1, 1]))))
    with pytest.raises(SimulationError, match="cube.obj, line 3: a vertex must be 'v x y z'"):
        read_sim_scene(tmp_path / "mesh.json")


@pytest.mark.parametrize("other, named", [
    (_box("b", (0.0, 0.095, 0.05)), "objects 'a' and 'b' overlap by 5.0 mm at the start"),
    (_box("b", (0.0, 0.3, 0.045)), "objects 'table' and 'b' overlap by 5.0 mm at the start"),
])
def test_objects_overlapping_at_the_start_are_named(other, named):
    scene = sim_scene_from_dict({"objects": [_box("a"), other]})
    with physics_client() as client, pytest.raises(SimulationError) as caught:
        build_world(client, scene)
    assert named in str(caught.value) and "the physics would throw them apart" in str(caught.value)


def test_a_slight_overlap_is_no_error_and_resting_is_touching():
    scene = sim_scene_from_dict({"objects": [_box("a"), _box("b", (0.0, 0.0995, 0.05)),
                                             _box("c", (0.0, 0.3, 0.05))]})
    with physics_client() as client:
        bodies = build_world(client, scene)
        assert touching_pairs(client, bodies) == {("a", "b"), ("a", "table"), ("b", "table"), ("c", "table")}
        assert touching_pairs(client, bodies, pairs=[("a", "c"), ("b", "a")]) == {("a", "b")}


def test_build_takes_a_sim_scene():
    with physics_client() as client, pytest.raises(SimulationError, match="must be of type SimScene"):
        build_world(client, str(SIM_SCENES / "scene1.json"))


def test_json_form_reads_back_to_the_same_scene(tmp_path):
    for number in (1, 2, 3):
        scene = read_sim_scene(SIM_SCENES / f"scene{number}.json")
        assert sim_scene_from_dict(json.loads(json.dumps(sim_scene_to_dict(scene)))) == scene


def test_a_mesh_object_rests_on_the_table_and_carries_a_sphere(tmp_path):
    (tmp_path / "cube.obj").write_text(CUBE_OBJ)
    sphere = {"id": "ball", "shape": "sphere", "size": [0.05], "pose": {"position": [0, 0, 0.125]}, "mass": 0.1}
    (tmp_path / "scene.json").write_text(json.dumps({"objects": [
        {"id": "cube", "shape": "mesh", "mesh": "cube.obj", "size": [0.1, 0.1, 0.1],
         "pose": {"position": [0, 0, 0.05]}, "mass": 0.2}, sphere]}))
    touching, supports = _settled_graph(read_sim_scene(tmp_path / "scene.json"))
    assert supports == {"table": None, "cube": "table", "ball": "cube"}
    assert touching == {("cube", "table"), ("ball", "cube")}


# ------------------------------------------------------------------------------------------ the paper's scenes


@pytest.mark.parametrize("number", [1, 2, 3])
def test_paper_scene_settles_to_the_reasoners_scene_graph(number):
    sim_scene = read_sim_scene(SIM_SCENES / f"scene{number}.json")
    want = read_scene(SCENES / f"scene{number}.json")
    assert [obj.id for obj in sim_scene.objects] == [obj.id for obj in want.objects if obj.id != "table" and
                                                     not obj.hand]
    with physics_client() as client:
        bodies = build_world(client, sim_scene)
        steps = settle(client, bodies.values())
        assert steps < 2400, "the scene never came to rest"
        for obj in sim_scene.objects:  # everything stays where it was put
            position, _ = p.getBasePositionAndOrientation(bodies[obj.id], physicsClientId=client)
            assert math.dist(position, obj.pose.position) < 0.001, obj.id
        graph = contact_graph(client, bodies, sim_scene.name, {obj.id: obj.label for obj in sim_scene.objects})
    assert _graph(scene_from_dict(graph)) == _graph(want)


def test_paper_scenes_leave_room_for_the_robot_and_face_the_camera():
    for number in (1, 2, 3):
        scene = read_sim_scene(SIM_SCENES / f"scene{number}.json")
        base = scene.robot.base.position
        centre = [sum(obj.pose.position[i] for obj in scene.objects) / len(scene.objects) for i in range(2)]
        assert 0.55 <= math.dist(base[:2], centre) <= 0.75  # scene 2: 0.7 m, to push the apple away (its comment)
        assert all(math.dist(obj.pose.position[:2], (0, 0)) < 0.3 for obj in scene.objects)
        eye, target = scene.camera.position, scene.camera.target
        assert 1.0 <= math.dist(eye, target) <= 1.3
        elevation = math.degrees(math.asin((eye[2] - target[2]) / math.dist(eye, target)))
        assert 40 <= elevation <= 60
        assert eye[0] > 0 > base[0]  # the camera on the side opposite the robot
        assert scene.comment and all(obj.comment for obj in scene.objects)


def test_contacts_are_cheap_enough_for_every_step():
    scene = read_sim_scene(SIM_SCENES / "scene1.json")
    pairs = [("cup", "box"), ("cup", "red_pedestal"), ("apple", "red_pedestal"), ("apple", "cup")]
    with physics_client() as client:
        bodies = build_world(client, scene)
        start = time.perf_counter()
        for _ in range(100):
            found = touching_pairs(client, bodies, pairs)
        per_call = (time.perf_counter() - start) / 100
    assert found == {("box", "cup"), ("cup", "red_pedestal"), ("apple", "red_pedestal")}
    assert per_call < 0.005  # measured about 0.1 ms for four pairs


# ------------------------------------------------------------------------------------------ random layouts


def test_the_same_seed_gives_the_same_layout():
    first, again, other = random_layout(11), random_layout(11), random_layout(12)
    assert sim_scene_to_dict(first.scene) == sim_scene_to_dict(again.scene)
    assert first == again
    assert sim_scene_to_dict(first.scene) != sim_scene_to_dict(other.scene)
    with pytest.raises(SimulationError, match="the seed must be a whole number of 0 or more"):
        random_layout(-1)


def test_layouts_have_stacks_rows_and_singles_of_every_shape_within_the_sizes():
    layouts = [random_layout(seed) for seed in range(30)]
    assert all(len(layout.scene.objects) == 8 for layout in layouts[:10])
    assert sum(bool(layout.stacks) and bool(layout.rows) for layout in layouts) >= 15  # 18 of these 30
    assert {len(stack) for layout in layouts for stack in layout.stacks} == {2, 3}
    assert {len(row) for layout in layouts for row in layout.rows} == {2, 3, 4}
    labels = {obj.label for layout in layouts for obj in layout.scene.objects}
    assert labels == {kind.replace("_", " ") for kind in SIZES}
    for layout in layouts:
        for obj in layout.scene.objects:
            assert all(0.02 <= length <= 0.25 for length in obj.size), obj
            assert all(abs(v) <= 0.3 for v in obj.pose.position[:2]), obj


def test_settled_layouts_have_their_intended_graph():
    # Measured: the settled graph is exactly the intended one for seeds 0 to 499 (3989 objects); tested on 30.
    for seed in range(30):
        layout = random_layout(seed)
        touching, supports = _settled_graph(layout.scene)
        assert supports == {"table": None, **layout.supports}, seed
        assert touching == layout.touching, seed
