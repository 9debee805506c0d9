"""``afford perceive``: a depth image in, the scene JSON with its clouds and a picture out."""

import argparse
import json

import numpy as np
import pytest

from geometry.clouds import read_labelled_cloud
from geometry.perceive_cli import read_pose, register
from geometry.synthetic import known_scenes, render, write_cloud, write_depth_image
from reasoner.errors import CloudError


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
