"""The grounding plug-in: afford analyze on a scene with point clouds fills the move(object, T) primitives of the
permitted actions with R and p, approaching from above, or from the side for pushing."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import reasoner.grounding
from geometry.io.clouds import read_labelled_cloud, write_labelled_cloud
from geometry.directions import approach_directions
from geometry.directions.sphere import (DEFAULT_RIM, DEFAULT_SAMPLES, PAST, PREFERENCE_BAND, SIDE_TOLERANCE,
                                        best_side_approach, forbidden_mask, sphere_sampling)
from geometry.synthetic.example_clouds import SHIPPED, scene1_clouds
from geometry.synthetic.surfaces import box_surface
from reasoner.cli import main

ROOT = Path(__file__).resolve().parents[2]
SCENE = ROOT / "scenes" / "scene1_clouds.json"


@pytest.fixture(scope="module")
def cup_json():
    from contextlib import redirect_stdout
    from io import StringIO

    out = StringIO()
    with redirect_stdout(out):
        assert main(["analyze", str(SCENE), "--main", "cup", "--json"]) == 0
    return {(e["action"], tuple(sorted(e["bindings"].items()))): e for e in json.loads(out.getvalue())["actions"]}


def entry(data, action):
    return next(e for (a, _), e in data.items() if a == action)


def test_the_shipped_clouds_are_the_generated_ones():
    shipped, generated = read_labelled_cloud(SHIPPED), scene1_clouds()
    assert shipped.keys() == generated.keys()
    for name in generated:
        assert np.allclose(shipped[name], generated[name], atol=1e-6)


def test_permitted_actions_carry_grounded_moves_and_denied_ones_none(cup_json):
    push = entry(cup_json, "push")
    assert push["verdict"] == "permitted" and push["grounding_error"] is None
    assert [step["text"] for step in push["grounded"]] == [p["text"] for p in push["primitives"]]
    assert "grounded" not in entry(cup_json, "cut")  # denied: nothing to ground


def test_every_move_has_a_rotation_and_the_translation_its_transform_names(cup_json):
    for e in cup_json.values():
        for step, primitive in zip(e.get("grounded", ()), e["primitives"]):
            if primitive["primitive"] != "move":
                assert step["rotation"] is None
                continue
            R, a = np.array(step["rotation"]), np.array(step["approach"])
            assert np.allclose(R @ R.T, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(R), 1)
            assert np.allclose(R[:, 2], -a, atol=1e-9)  # the tool's z axis goes into the object
            t = primitive["transform"]
            expected = {"object": 0 * a, "approach": t["offset"] * a, "up": t["offset"] * np.array([0, 0, 1.0]),
                        "push": -t["offset"] * a}[t["direction"]]
            assert np.allclose(step["translation"], expected, atol=1e-9)


def test_grasping_the_cup_comes_from_above_and_pushing_it_from_a_free_side(cup_json):
    clouds = read_labelled_cloud(SHIPPED)
    directions = approach_directions(clouds, "cup")
    grasp = np.array(entry(cup_json, "grasp")["grounded"][0]["approach"])
    assert np.allclose(grasp, [0, 0, 1])
    push = np.array(entry(cup_json, "push")["grounded"][0]["approach"])
    assert abs(push[2]) < np.sin(np.radians(10))  # horizontal
    # the box is at -x and the red pedestal at +x: the hand comes in, and the cup moves, along y
    assert abs(push[0]) < 0.2
    assert not directions.is_forbidden(push)  # the hand's side is free
    for neighbour in directions.neighbours:  # and the cup moves towards none of its neighbours
        assert -push @ neighbour.towards <= np.sin(np.radians(directions.rim)), neighbour.object


def test_a_ball_is_pushed_along_its_support_though_its_fan_forbids_every_line_both_ways():
    # A ball's near side towards the table below fans its cluster axes out 20 degrees around -z: their half-spheres
    # forbid every level direction and, of the lines tilted up to 10 degrees, the lower end. The hand may come from
    # slightly above (its side free) and move the ball slightly down along the table, which lies below, not ahead.
    up = np.array([0, 0, 1.0])
    tilt, turns = np.radians(20), np.radians(np.arange(0, 360, 45))
    axes = np.column_stack([np.sin(tilt) * np.cos(turns), np.sin(tilt) * np.sin(turns), -np.cos(tilt) * np.ones(8)])
    sphere = sphere_sampling(DEFAULT_SAMPLES)
    forbidden = forbidden_mask(sphere, axes, DEFAULT_RIM)
    level = np.abs(sphere @ up) <= np.sin(np.radians(SIDE_TOLERANCE))
    both_ways = level & ~forbidden & ~forbidden_mask(-sphere, axes, DEFAULT_RIM)
    assert not both_ways.any()  # the paper's half-spheres, both ways: no line
    towards = np.array([[0, 0, -1.0]])  # the table: the mean of its axes
    for preferred in ((-1.0, 0, 0), (0, 1.0, 0)):
        push = best_side_approach(sphere, forbidden, axes, towards, up, DEFAULT_RIM, preferred=np.array(preferred))
        assert push is not None, push
        level = push[:2] / np.linalg.norm(push[:2])
        # the preferred side: the fan forbids the lines nearest to it (the nearest free one is 6 to 9 degrees off),
        # and the band's degrees count from there
        assert level @ preferred[:2] > np.cos(np.radians(10 + PREFERENCE_BAND)), push
        assert 0 < push[2] <= np.sin(np.radians(SIDE_TOLERANCE)) + 1e-9  # from slightly above
        assert not forbidden_mask(push[None], axes, DEFAULT_RIM)[0]  # the hand's side is free
    # a neighbour at -x: the hand prefers +x, but the ball may not move towards the neighbour, only past it
    push = best_side_approach(sphere, forbidden, axes, np.array([[0, 0, -1.0], [-1.0, 0, 0]]), up, DEFAULT_RIM,
                              preferred=np.array([1.0, 0, 0]))
    assert push is not None and push[0] <= np.sin(np.radians(PAST)), push


def test_the_table_shows_the_grounded_primitives(capsys):
    assert main(["analyze", str(SCENE), "--main", "cup"]) == 0
    out = capsys.readouterr().out
    assert "grounded primitives" in out
    assert "move(cup, T[pre_contact]): p = [" in out


def test_an_object_without_a_cloud_is_named_and_the_rest_still_grounds(tmp_path, capsys):
    clouds = scene1_clouds()
    del clouds["apple"]
    write_labelled_cloud(tmp_path / "clouds.npz", clouds)
    scene = json.loads(SCENE.read_text())
    scene["clouds"] = "clouds.npz"
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    assert main(["analyze", str(tmp_path / "scene.json"), "--main", "cup", "--secondary", "apple", "--json"]) == 0
    by_action = {e["action"]: e for e in json.loads(capsys.readouterr().out)["actions"]}
    put = by_action["put_on_top"]  # its move(apple, T[above]) has no cloud to go by
    assert put["verdict"] == "permitted" and put["grounded"] == []
    assert "apple has no point cloud" in put["grounding_error"]
    assert by_action["grasp"]["grounding_error"] is None and by_action["grasp"]["grounded"]


def test_without_a_grounding_plugin_the_user_is_told(monkeypatch, capsys):
    monkeypatch.setattr(reasoner.grounding, "find_grounder", lambda: None)  # as without the geometry extra
    assert main(["analyze", str(SCENE), "--main", "cup"]) == 0
    assert "no grounding plug-in is installed" in capsys.readouterr().out


def test_no_side_approach_for_an_object_boxed_in_on_four_sides():
    clouds = {"main": box_surface((0.06, 0.06, 0.06), (0, 0, 0.03), 3000, 0)}
    for i, (x, y) in enumerate([(0.065, 0), (-0.065, 0), (0, 0.065), (0, -0.065)]):
        clouds[f"wall{i}"] = box_surface((0.07 if y else 0.07, 0.07, 0.08), (x, y, 0.04), 3000, i + 1)
    directions = approach_directions(clouds, "main")
    assert directions.side_approach(np.array([0, 0, 1.0])) is None
    assert directions.approach is not None and directions.approach[2] > 0.9  # from above it is free


def test_an_object_whose_cloud_has_another_name_is_ungrounded_with_the_clouds_names_said(tmp_path):
    clouds = scene1_clouds()
    clouds["ghost"] = clouds.pop("apple")
    write_labelled_cloud(tmp_path / "clouds.npz", clouds)
    scene = json.loads(SCENE.read_text())
    scene["clouds"] = "clouds.npz"
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    done = subprocess.run([sys.executable, "-m", "reasoner.cli", "analyze", str(tmp_path / "scene.json"), "--main",
                           "apple", "--json"], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    errors = {entry["grounding_error"] for entry in json.loads(done.stdout)["actions"] if "grounding_error" in entry}
    assert errors == {f"move(apple, ...): apple has no point cloud (the clouds are named "
                      f"{', '.join(sorted(clouds))}; a cloud's name is its object's id)"}
