"""The executor (sim/executor.py, sim/execution/): the required actions succeed on their scenes and agree with their
event chains, a denied action is refused before any motion, an obstacle put in the hand's way and a slippery grasp
are reported as failures, the camera's clouds drive an execution too, and `afford execute` answers bad input with
one line and exit code 2. pybullet in DIRECT mode."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import pybullet as p
import pytest

from conftest import ROOT, SCENES
from reasoner.cli import main
from reasoner.errors import SimulationError
from sim.executor import ActionRefused, execute, open_world, prepare, run
from sim.world import read_sim_scene

SIM = SCENES / "sim"

#: The required executions: (scene file, action, main, primary, secondary). Push, pick and place and put on top as
#: in the paper's Fig. 11, push apart and take down, each on an instance of the paper's scenes that Table 2 permits;
#: push together, which Table 2 denies in every column, on a scene of our own (docs/sim.md, execution); and uncover by
#: pick and place, which needs object knowledge: the lid of uncover.json is known to cover its jar.
REQUIRED = {
    "push_orange": ("scene3.json", "push", "orange", None, None),
    "push_apple": ("scene2.json", "push", "apple", None, None),
    "pick_and_place": ("scene2.json", "pick_and_place", "apple", None, "blue_plate"),
    "put_on_top": ("scene2.json", "put_on_top", "apple", None, "blue_plate"),
    "push_apart": ("scene2.json", "push_apart", "apple", "yellow_pedestal", None),
    "take_down": ("scene3.json", "take_down", "orange", None, None),
    "push_together": ("push_together.json", "push_together", "box", None, "block"),
    "uncover_by_pick_and_place": ("uncover.json", "uncover_by_pick_and_place", "lid", "jar", "table"),
}


def _poses(world):
    return {name: p.getBasePositionAndOrientation(body, physicsClientId=world.client)
            for name, body in world.bodies.items()}


@pytest.fixture(scope="module")
def push_run(tmp_path_factory):
    """`afford execute` of the push of scene 3's orange, with --json and --record: (exit code, JSON, record folder)."""
    folder = tmp_path_factory.mktemp("push") / "record"
    import io
    from contextlib import redirect_stdout

    out = io.StringIO()
    with redirect_stdout(out):
        code = main(["execute", str(SIM / "scene3.json"), "--action", "push", "--main", "orange", "--json",
                     "--record", str(folder)])
    return code, json.loads(out.getvalue()), folder


def test_push_succeeds_and_its_observed_chain_is_the_ontologys(push_run, kb):
    code, result, folder = push_run
    assert code == 0 and result["success"] and result["reason"] is None
    assert result["bindings"] == {"hand": "hand", "main": "orange", "main_support": "board"}
    expected = [(row.first, row.second, list(row.relations)) for row in kb.action("push").rows]
    assert [(row["first"], row["second"], row["relations"]) for row in result["expected_sec"]] == expected
    assert [(row["first"], row["second"], row["relations"]) for row in result["observed_sec"]] == expected
    assert result["similarity"] == 1.0 and result["chains_agree"] and result["goal_held"]
    assert result["moved"]["orange"] == pytest.approx(0.1, abs=0.02)  # the push offset from the contact, and a roll
    assert result["grounded"][0]["approach"][0] < -0.9  # from the robot's side (at -x), away from it
    assert [step["text"] for step in result["primitives"]] == [
        "move(orange, T[pre_contact])", "move(orange, T[at_object])", "move(orange, T[push_through])",
        "move(orange, T[retreat])", "goal check"]
    assert {"grounded", "timings", "hand_rotation"} <= set(result)
    assert result["timings"]["simulated"] > 1.0
    timeline = json.loads((folder / "timeline.json").read_text())
    assert timeline["chains"]["agrees"] and timeline["chains"]["steps"] == result["keyframe_steps"]
    assert (folder / "before" / "color.png").is_file() and (folder / "after" / "color.png").is_file()


@pytest.mark.parametrize("name", REQUIRED)
def test_the_required_actions_succeed_on_their_scenes(name, kb):
    scene, action, main_object, primary, secondary = REQUIRED[name]
    result = execute(SIM / scene, action, main_object, primary, secondary, kb=kb)
    assert result.success, result.reason
    assert result.comparison.agrees and result.similarity == 1.0 and result.goal_held
    assert result.bindings["main"] == main_object
    observed = [row.relations for row in result.comparison.observed.rows]
    assert observed == [row.relations for row in kb.action(action).rows]


def test_a_denied_action_is_refused_before_any_motion(kb):
    with open_world(SIM / "scene1.json") as world:
        before, arm = _poses(world), [s[0] for s in p.getJointStates(world.arm.body, world.arm.joints,
                                                                      physicsClientId=world.client)]
        with pytest.raises(ActionRefused, match="cut of 'cup' is refused before any motion: the reasoner says "
                                                "denied .*topology 2") as refused:
            prepare(world, kb, "cut", "cup")
        assert refused.value.reasons and _poses(world) == before
        assert [s[0] for s in p.getJointStates(world.arm.body, world.arm.joints,
                                               physicsClientId=world.client)] == arm


def test_without_its_knowledge_the_lid_is_not_lifted_off_and_with_it_the_pads_keep_above_its_bottom(kb):
    scene = read_sim_scene(SIM / "uncover.json")
    unknown = dataclasses.replace(scene, objects=tuple(dataclasses.replace(obj, categories=(), facts=())
                                                       for obj in scene.objects))
    with open_world(unknown) as world:
        with pytest.raises(ActionRefused, match="needs knowledge"):
            prepare(world, kb, "uncover_by_pick_and_place", "lid", "jar", "table")
    with open_world(scene) as world:
        plan = prepare(world, kb, "uncover_by_pick_and_place", "lid", "jar", "table")
    grasp_height = plan.grounded[1].target[2] + plan.raised  # the TCP when the fingers close on the 2 cm lid
    assert plan.raised > 0 and grasp_height - 0.02 >= 0.10 + 0.005 - 1e-3  # pad tips above the lid's bottom (10 cm)


def test_an_object_put_in_the_hands_way_after_grounding_fails_the_execution(kb):
    with open_world(SIM / "scene3.json") as world:
        plan = prepare(world, kb, "push", "orange")
        x, y, _ = plan.grounded[0].target  # where the hand comes to push from
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.03, 0.03, 0.03], physicsClientId=world.client)
        world.bodies["crate"] = p.createMultiBody(0.5, shape, basePosition=[x, y + 0.02, 0.03],
                                                  physicsClientId=world.client)
        result = run(world, plan)
    assert not result.success
    assert "crate" in result.reason
    assert not result.comparison.agrees  # the hand never reached the orange


def test_a_grasp_of_a_slippery_object_fails(kb):
    scene = read_sim_scene(SIM / "scene3.json")
    slippery = tuple(dataclasses.replace(obj, friction=0.05) if obj.id == "orange" else obj for obj in scene.objects)
    result = execute(dataclasses.replace(scene, objects=slippery), "take_down", "orange", kb=kb)
    assert not result.success
    assert result.reason.startswith("the grasp slipped: orange")
    assert result.moved["orange"] < 0.02  # it stayed on the board


def test_the_cameras_clouds_drive_a_pick_and_place(kb):
    result = execute(SIM / "pick_and_place.json", "pick_and_place", "orange", secondary="blue_plate", kb=kb,
                     clouds="camera")
    assert result.success, result.reason
    assert result.source == "camera" and "perception" in result.timings and result.similarity == 1.0


def test_a_pose_out_of_reach_is_bad_input_named_before_any_motion(kb, tmp_path):
    scene = json.loads((SIM / "scene3.json").read_text())
    scene["robot"]["base"]["position"] = [-1.05, 0.0, 0.0]  # the orange 1.1 m away, beyond the arm's 0.8 m
    (tmp_path / "far.json").write_text(json.dumps(scene))
    with pytest.raises(SimulationError, match=r"move\(orange, T\[pre_contact\]\) at \(0\.06\d, .*\) m is out of "
                                              "the arm's reach"):
        execute(tmp_path / "far.json", "take_down", "orange", kb=kb)


@pytest.mark.parametrize("arguments, message", [
    (["--action", "fly", "--main", "cup"], "the ontology has no action 'fly'"),
    (["--action", "push", "--main", "mug"], "the main 'mug' is not an object of the simulation scene 'scene 1'"),
    (["--action", "push", "--main", "cup", "--seed", "-1"], "--seed: expected a seed of 0 or more"),
])
def test_bad_input_is_one_line_and_exit_code_2_with_nothing_written(arguments, message, tmp_path, capsys):
    record = tmp_path / "record"
    assert main(["execute", str(SIM / "scene1.json"), *arguments, "--record", str(record)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not record.exists()


def test_overlapping_objects_and_a_gui_without_display_are_bad_input(tmp_path, capsys, monkeypatch):
    box = {"shape": "box", "size": [0.1, 0.1, 0.1], "mass": 0.2}
    scene = tmp_path / "overlap.json"
    scene.write_text(json.dumps({"objects": [{"id": "a", "pose": {"position": [0, 0, 0.05]}, **box},
                                             {"id": "b", "pose": {"position": [0.05, 0, 0.05]}, **box}]}))
    assert main(["execute", str(scene), "--action", "push", "--main", "a"]) == 2
    assert "objects 'a' and 'b' overlap by" in capsys.readouterr().err
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["execute", str(SIM / "scene3.json"), "--action", "push", "--main", "orange", "--gui"]) == 2
    assert "--gui needs a display" in capsys.readouterr().err


def test_a_refused_action_exits_2_with_its_reasons_on_one_line_and_no_traceback():
    done = subprocess.run([sys.executable, "-m", "reasoner.cli", "execute", str(SIM / "scene1.json"), "--action",
                           "take_down", "--main", "cup"], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.startswith("afford: error: take_down of 'cup' is refused before any motion")
    assert done.stderr.count("\n") == 1


CUBE_OBJ = "".join(f"v {x} {y} {z}\n" for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)) + \
    "f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n"


def test_the_simulators_clouds_lie_on_the_objects_surfaces_in_the_world_frame(tmp_path):
    import numpy as np

    from sim.execution.clouds import simulator_clouds
    from sim.world import build_world, physics_client, sim_scene_from_dict

    (tmp_path / "cube.obj").write_text(CUBE_OBJ)
    turned = [0.0, 0.0, float(np.sin(0.3)), float(np.cos(0.3))]  # 0.6 rad about z
    scene = sim_scene_from_dict({"objects": [
        {"id": "box", "shape": "box", "size": [0.1, 0.06, 0.04], "pose": {"position": [0, 0, 0.02],
                                                                          "orientation": turned}, "mass": 0.2},
        {"id": "ball", "shape": "sphere", "size": [0.08], "pose": {"position": [0.2, 0, 0.04]}, "mass": 0.2},
        {"id": "can", "shape": "cylinder", "size": [0.06, 0.1], "pose": {"position": [0, 0.2, 0.05]}, "mass": 0.2},
        {"id": "cube", "shape": "mesh", "mesh": "cube.obj", "size": [0.05, 0.05, 0.05],
         "pose": {"position": [0.2, 0.2, 0.025]}, "mass": 0.2}]}, base=tmp_path)
    with physics_client() as client:
        bodies = build_world(client, scene)
        clouds = simulator_clouds(client, bodies, seed=3)
        again = simulator_clouds(client, bodies, seed=3)  # seeded: the same world, the same cloud
        assert all(np.array_equal(again[name], points) for name, points in clouds.items())
    rotation = np.array(p.getMatrixFromQuaternion(turned)).reshape(3, 3)
    local = (clouds["box"] - [0, 0, 0.02]) @ rotation  # into the box's frame
    assert np.allclose(np.max(np.abs(local) / [0.05, 0.03, 0.02], axis=1), 1.0)
    assert np.allclose(np.linalg.norm(clouds["ball"] - [0.2, 0, 0.04], axis=1), 0.04)
    can = clouds["can"] - [0, 0.2, 0.05]
    assert np.all(np.isclose(np.hypot(can[:, 0], can[:, 1]), 0.03) | np.isclose(np.abs(can[:, 2]), 0.05))
    cube = clouds["cube"] - [0.2, 0.2, 0.025]
    assert np.allclose(np.max(np.abs(cube), axis=1), 0.025)
    assert clouds["table"][:, 2].max() == pytest.approx(0.0, abs=1e-9) and len(clouds["table"]) == 60_000
