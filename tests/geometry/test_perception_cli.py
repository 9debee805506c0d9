"""``afford perceive``: a depth image in, the scene JSON with its clouds and a picture out."""

import argparse
import json
import re
import subprocess
import sys

import numpy as np
import pytest

from geometry.io.clouds import read_labelled_cloud
from geometry.perception.cli import read_pose, register
from geometry.perception.pipeline import perceive, read_label_source, read_observation
from geometry.synthetic.raycast import known_scenes, render, write_cloud, write_depth_image
from reasoner.errors import CloudError, OutputError
from reasoner.scene import scene_to_dict


def _parse(argv):
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    return parser.parse_args(argv)


@pytest.fixture(scope="module")
def frame():
    return render(known_scenes()["stack"].shapes, noise=0.002, seed=1)


def test_perceive_writes_scene_clouds_and_plot(tmp_path, frame, capsys):
    write_depth_image(frame, tmp_path / "depth.png", tmp_path / "camera.json")
    np.save(tmp_path / "pose.npy", frame.camera.pose)
    args = _parse(["perceive", str(tmp_path / "depth.png"), "--intrinsics", str(tmp_path / "camera.json"),
                   "--camera-pose", str(tmp_path / "pose.npy"), "--out", str(tmp_path / "scene.json"),
                   "--plot", str(tmp_path / "scene.png")])
    assert args.run(args) == 0
    scene = json.loads((tmp_path / "scene.json").read_text())
    assert scene["clouds"] == "scene.npz"
    ids = {entry["id"] for entry in scene["objects"]}
    assert ids == {"table", "segment_1", "segment_2"}
    clouds = read_labelled_cloud(tmp_path / "scene.npz")
    assert set(clouds) == ids
    assert abs(np.median(clouds["table"][:, 2])) < 0.005  # world frame: the table top is z = 0
    assert (tmp_path / "scene.png").stat().st_size > 10_000
    assert "wrote" in capsys.readouterr().out


def test_label_image_and_names_give_the_ids(tmp_path, frame, capsys):
    write_cloud(frame, tmp_path / "cloud.ply")
    valid = np.isfinite(frame.points_camera()).all(axis=1)
    np.save(tmp_path / "labels.npy", frame.labels.reshape(-1)[valid])
    (tmp_path / "names.json").write_text(json.dumps({str(i): name for i, name in enumerate(frame.names)}))
    args = _parse(["perceive", str(tmp_path / "cloud.ply"), "--labels", str(tmp_path / "labels.npy"),
                   "--label-names", str(tmp_path / "names.json")])
    assert args.run(args) == 0
    scene = json.loads(capsys.readouterr().out)
    objects = {entry["id"]: entry for entry in scene["objects"]}
    assert set(objects) == {"table", "base", "top"}
    assert objects["top"] == {"id": "top", "label": "top", "on": "base"}


def test_bad_input_is_a_cloud_error(tmp_path):
    (tmp_path / "notes.txt").write_text("not a cloud")
    with pytest.raises(CloudError, match="unknown input format"):
        args = _parse(["perceive", str(tmp_path / "notes.txt")])
        args.run(args)
    with pytest.raises(CloudError, match="no such file"):
        args = _parse(["perceive", str(tmp_path / "missing.ply")])
        args.run(args)


def test_camera_pose_is_read_from_numbers_or_files(tmp_path):
    assert np.array_equal(read_pose(" ".join(["1", "0", "0", "0"] * 4)), np.tile([1.0, 0, 0, 0], (4, 1)))
    np.savetxt(tmp_path / "pose.txt", np.eye(4))
    assert np.array_equal(read_pose(str(tmp_path / "pose.txt")), np.eye(4))
    with pytest.raises(CloudError, match="16 numbers"):
        read_pose("1 2 3")


@pytest.fixture
def no_work(monkeypatch):
    """Make the pipeline fail if it runs: the checks these tests make come before any work."""
    def fail(*args, **kwargs):
        raise AssertionError("the pipeline ran before the outputs were checked")

    monkeypatch.setattr("geometry.perception.pipeline.perceive_file", fail)


@pytest.mark.parametrize("inputs, out, plot, message", [
    (["victim.ply"], "victim.ply", None, "victim.ply: --out would overwrite the input victim.ply"),
    (["lab.npz"], "lab.json", None, "lab.npz: the clouds of --out would overwrite the input lab.npz"),
    (["cloud.ply", "--labels", "lab.npz"], "lab.json", None,
     "lab.npz: the clouds of --out would overwrite the input lab.npz"),
    (["cloud.ply"], "same.npz", None, "same.npz: --out names the scene JSON, whose clouds go to the .npz"),
    (["depth.png"], None, "depth.png", "depth.png: --plot would overwrite the input depth.png"),
    (["cloud.ply"], "scene.png", "scene.png", "scene.png: --plot would overwrite --out"),
])
def test_outputs_never_overwrite_an_input_or_each_other(tmp_path, monkeypatch, no_work, inputs, out, plot, message):
    monkeypatch.chdir(tmp_path)
    for name in ("victim.ply", "lab.npz", "cloud.ply", "depth.png", "same.npz"):
        (tmp_path / name).write_bytes(b"input " + name.encode())
    argv = ["perceive", *inputs] + (["--out", out] if out else []) + (["--plot", plot] if plot else [])
    with pytest.raises(OutputError, match=f"^{re.escape(message)}"):
        args = _parse(argv)
        args.run(args)
    for name in ("victim.ply", "lab.npz", "cloud.ply", "depth.png", "same.npz"):
        assert (tmp_path / name).read_bytes() == b"input " + name.encode()


@pytest.mark.parametrize("option, name, message", [
    ("--out", "nodir/scene.json", "no such directory nodir"),
    ("--out", ".", "is a directory"),
    ("--out", "", "the file name is empty"),
    ("--plot", "nodir/scene.png", "no such directory nodir"),
    ("--plot", ".", "is a directory"),
    ("--plot", "", "the file name is empty"),
    ("--plot", "scene.txt", ".txt is not a picture format matplotlib writes"),
    ("--plot", "scene", "no suffix names a picture format"),
])
def test_out_and_plot_are_checked_before_any_work(tmp_path, monkeypatch, no_work, option, name, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "cloud.ply").write_text("ply\n")
    with pytest.raises(OutputError, match=message):
        args = _parse(["perceive", "cloud.ply", option, name])
        args.run(args)


def test_a_pose_written_to_4_decimals_is_a_rigid_transform(tmp_path, frame):
    np.savetxt(tmp_path / "pose.txt", frame.camera.pose, fmt="%.4f")  # orthonormal to about 1e-4 per entry
    np.savez(tmp_path / "cloud.npz", points=frame.points_world()[::97])
    observation = read_observation(tmp_path / "cloud.npz", read_pose(str(tmp_path / "pose.txt")))
    assert np.allclose(observation.points, frame.points_camera()[::97], atol=1e-3, equal_nan=True)


def test_a_pose_file_of_16_numbers_in_any_shape_is_read_row_major_and_other_counts_are_refused(tmp_path, frame):
    pose = frame.camera.pose
    np.save(tmp_path / "flat.npy", pose.reshape(-1))
    np.savetxt(tmp_path / "row.txt", pose.reshape(1, -1))
    np.savetxt(tmp_path / "wide.txt", pose.reshape(2, 8))
    for name in ("flat.npy", "row.txt", "wide.txt"):
        assert np.array_equal(read_pose(str(tmp_path / name)), pose)
    np.save(tmp_path / "short.npy", pose.reshape(-1)[:15])
    np.savetxt(tmp_path / "tall.txt", np.vstack([pose, pose]))
    for name, shape in (("short.npy", r"\(15,\)"), ("tall.txt", r"\(8, 4\)")):
        with pytest.raises(CloudError, match=f"expected 16 numbers \\(a 4 x 4 matrix\\), got shape {shape}"):
            read_pose(str(tmp_path / name))
    assert np.array_equal(read_pose(" ".join(map(str, pose.reshape(-1)))), pose)


@pytest.mark.parametrize("text, message", [
    ("nope.npy", "nope.npy: no such file"),
    (".", "is a directory"),
    ("1 0 0 0  0 1 0 0  0 0 1 0  0 0 0 x", "neither a file nor 16 numbers"),
])
def test_a_pose_that_is_no_file_nor_16_numbers_says_why(tmp_path, monkeypatch, text, message):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(CloudError, match=message):
        read_pose(text)


@pytest.mark.parametrize("name, message", [
    (None, "the name of label 1 must be a non-empty string, got None"),
    ([1, 2], "the name of label 1 must be a non-empty string"),
    ({"a": 1}, "the name of label 1 must be a non-empty string"),
    ("", "the name of label 1 must be a non-empty string, got ''"),
    ("hand", "label 1 is named 'hand', but object id 'hand' is kept for the robot's hand"),
])
def test_label_names_must_be_non_empty_strings_and_not_the_hand(tmp_path, frame, name, message):
    np.save(tmp_path / "labels.npy", frame.labels.reshape(-1))
    names = {str(i): value for i, value in enumerate(frame.names)}
    (tmp_path / "unused.json").write_text(json.dumps({**names, "99": name}))  # an object out of view: no segment
    (tmp_path / "used.json").write_text(json.dumps({**names, "1": name}))
    points = frame.points_camera()
    labels, unused = read_label_source(tmp_path / "labels.npy", len(points), tmp_path / "unused.json")
    assert {entry["id"] for entry in scene_to_dict(perceive(points, labels=labels, label_names=unused).scene)["objects"]} \
        == {"table", "base", "top"}
    labels, used = read_label_source(tmp_path / "labels.npy", len(points), tmp_path / "used.json")
    with pytest.raises(CloudError, match=f"^label names: {message}"):
        perceive(points, labels=labels, label_names=used)


def test_an_unused_empty_name_of_a_labelled_npz_is_kept_for_perceive_to_ignore(tmp_path):
    np.savez(tmp_path / "labels.npz", labels=np.array([0, 1, 1]), names=np.array(["table", "cup", ""]))
    assert read_label_source(tmp_path / "labels.npz", 3)[1] == {0: "table", 1: "cup", 2: ""}


def test_deeply_nested_label_names_are_one_cloud_error(tmp_path):
    np.save(tmp_path / "labels.npy", np.arange(3))
    (tmp_path / "names.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(CloudError, match="names.json: not a JSON mapping from label to name .nested too deeply"):
        read_label_source(tmp_path / "labels.npy", 3, tmp_path / "names.json")


@pytest.mark.parametrize("text, message", [
    ('["cup"]', r"not a JSON mapping from label to name \(a JSON list, not an object\)"),
    ('{"cup": "cup"}', "not a JSON mapping from label to name"),
    ("{", "not a JSON mapping from label to name"),
])
def test_label_names_that_are_no_mapping_from_label_to_name_say_so(tmp_path, text, message):
    np.save(tmp_path / "labels.npy", np.arange(3))
    (tmp_path / "names.json").write_text(text)
    with pytest.raises(CloudError, match=message):
        read_label_source(tmp_path / "labels.npy", 3, tmp_path / "names.json")


def test_labels_of_a_labelled_npz_keep_their_names_as_text_and_must_fit_64_bits(tmp_path):
    np.savez(tmp_path / "labels.npz", labels=np.array([0, 1, 1]), names=np.array([b"table", b"cup"]))
    assert read_label_source(tmp_path / "labels.npz", 3)[1] == {0: "table", 1: "cup"}
    np.save(tmp_path / "huge.npy", np.array([0, 2**63 + 5], dtype=np.uint64))
    with pytest.raises(CloudError, match="label 9223372036854775813 is too large"):
        read_label_source(tmp_path / "huge.npy", 2)


@pytest.mark.parametrize("given", [[], ["--labels"]], ids=["input", "labels"])
def test_an_unreadable_npz_input_or_label_source_is_one_cloud_error(tmp_path, given):
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.eye(3)))
    o3d.io.write_point_cloud(str(tmp_path / "cloud.ply"), cloud)
    (tmp_path / "empty.npz").write_bytes(b"")
    argv = ["perceive", str(tmp_path / "cloud.ply"), "--labels"] if given else ["perceive"]
    with pytest.raises(CloudError, match="empty.npz: not a readable .npz file"):
        args = _parse([*argv, str(tmp_path / "empty.npz")])
        args.run(args)


def test_perceive_with_out_runs_with_standard_output_closed(tmp_path, frame):
    write_depth_image(frame, tmp_path / "depth.png", tmp_path / "camera.json")
    np.save(tmp_path / "pose.npy", frame.camera.pose)
    command = [sys.executable, "-m", "reasoner.cli", "perceive", str(tmp_path / "depth.png"), "--intrinsics",
               str(tmp_path / "camera.json"), "--camera-pose", str(tmp_path / "pose.npy"), "--out",
               str(tmp_path / "scene.json")]
    done = subprocess.run(["sh", "-c", 'exec "$0" "$@" >&-', *command], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert json.loads((tmp_path / "scene.json").read_text())["clouds"] == "scene.npz"


def test_perceive_adds_each_frame_to_a_store_as_a_named_graph(tmp_path, frame, capsys):
    from reasoner.errors import StoreError
    from reasoner.store import open_store

    write_depth_image(frame, tmp_path / "depth.png", tmp_path / "camera.json")
    np.save(tmp_path / "pose.npy", frame.camera.pose)
    common = ["perceive", str(tmp_path / "depth.png"), "--intrinsics", str(tmp_path / "camera.json"),
              "--camera-pose", str(tmp_path / "pose.npy"), "--store", str(tmp_path / "store")]
    for when in ("2026-05-01T12:00:00Z", "2026-05-01T12:00:01Z"):
        args = _parse(common + ["--observed", when])
        assert args.run(args) == 0
        assert "added scene 'depth' observed at " + when in capsys.readouterr().out  # no scene JSON printed
    args = _parse(common + ["--observed", "2026-05-01T12:00:00Z"])
    with pytest.raises(StoreError, match="already"):
        args.run(args)
    with open_store(tmp_path / "store") as store:
        seen = store.observations()
        ids = store.query("PREFIX aff: <https://w3id.org/manipulation-affordances/ontology#> "
                          "SELECT DISTINCT ?g ?id WHERE { GRAPH ?g { ?o a aff:SceneObject ; aff:objectId ?id } }",
                          form="csv")
    assert [(o.scene, o.observed) for o in seen] == [("depth", "2026-05-01T12:00:00Z"),
                                                     ("depth", "2026-05-01T12:00:01Z")]
    rows = ids.splitlines()[1:]
    assert sorted(row.split(",")[1] for row in rows) == sorted(["segment_1", "segment_2", "table"] * 2)
    assert {row.split(",")[0] for row in rows} == {o.graph for o in seen}


def test_observed_without_a_store_is_refused_before_any_work(tmp_path):
    from reasoner.errors import StoreError

    args = _parse(["perceive", str(tmp_path / "missing.png"), "--observed", "2026-05-01T12:00:00Z"])
    with pytest.raises(StoreError, match="--observed is for --store"):
        args.run(args)


@pytest.mark.parametrize("split, count", [("on", 2), ("off", 1)])
def test_colour_split_tells_two_boxes_pressed_together_apart_only_when_on(tmp_path, capsys, split, count):
    """Two boxes of one height front to front are one LCCP segment; their colours (the --color image) part them."""
    import dataclasses

    from geometry.synthetic.raycast import Box

    shot = render([Box("red", (-0.05, 0.0, 0.05), (0.1, 0.1, 0.1)), Box("green", (0.05, 0.0, 0.05), (0.1, 0.1, 0.1))],
                  noise=0.002, seed=3)
    colours = np.zeros((*shot.depth.shape, 3), dtype=np.uint8)
    for name, rgb in (("table", (150, 110, 70)), ("red", (200, 40, 40)), ("green", (40, 180, 60))):
        colours[shot.labels == list(shot.names).index(name)] = rgb
    write_depth_image(dataclasses.replace(shot, colors=colours), tmp_path / "depth.png", tmp_path / "camera.json",
                      tmp_path / "colour.png")
    np.save(tmp_path / "pose.npy", shot.camera.pose)
    args = _parse(["perceive", str(tmp_path / "depth.png"), "--intrinsics", str(tmp_path / "camera.json"),
                   "--camera-pose", str(tmp_path / "pose.npy"), "--color", str(tmp_path / "colour.png"),
                   "--colour-split", split, "--out", str(tmp_path / "scene.json")])
    assert args.run(args) == 0
    ids = {entry["id"] for entry in json.loads((tmp_path / "scene.json").read_text())["objects"]}
    assert len(ids - {"table"}) == count
