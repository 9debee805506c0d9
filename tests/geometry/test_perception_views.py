"""Several views fused into one scene graph (``geometry.perception.fusion``): a contact one view cannot see is
recovered, and views that cannot be fused are one-line errors naming the view, through the API and ``afford
perceive`` (exit code 2, nothing written)."""

import re
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from geometry.perception.fusion import View, perceive_views
from geometry.perception.pipeline import perceive
from geometry.synthetic.raycast import Box, Camera, Cylinder, Sphere, look_at, render, write_depth_image
from reasoner.errors import CloudError

# A tall box with a ball against its back face: from the front the box hides the ball, from the side both show.
SHAPES = (Box("box", (0.0, 0.0, 0.10), (0.16, 0.08, 0.20)), Sphere("ball", (0.0, 0.09, 0.05), 0.05))
FRONT = Camera(pose=look_at((0.0, -0.8, 0.5), (0.0, 0.0, 0.05)))
SIDE = Camera(pose=look_at((0.7, 0.45, 0.55), (0.0, 0.05, 0.05)))
BELOW = Camera(pose=look_at((0.1, -0.5, -0.6), (0.0, 0.0, 0.0)))
SMALL = Camera(pose=SIDE.pose, width=320, height=240, fx=262.5, fy=262.5, cx=159.5, cy=119.5)
WALL = (Box("wall", (0.0, 0.0, 0.3), (1.5, 0.05, 1.0)),)
WALL_CAMERA = Camera(pose=look_at((0.0, -0.8, 0.3), (0.0, 0.0, 0.3)))  # level, facing the wall: no table in view
BALL = (Sphere("ball", (0.0, 0.09, 0.05), 0.05),)
CLOSE = Camera(pose=look_at((0.0, -0.2, 0.12), (0.0, 0.09, 0.05)))  # a ball filling the view: no plane at all


def _frame(camera, shapes=SHAPES, table=(1.2, 0.9), seed=0):
    return render(shapes, camera, table=table, noise=0.002, seed=seed)


def _view(frame, name):
    return View(frame.points_camera(), frame.camera.pose, labels=frame.labels.reshape(-1),
                label_names=dict(enumerate(frame.names)), shape=frame.depth.shape, name=name)


@pytest.fixture(scope="module")
def frames():
    return _frame(FRONT, seed=1), _frame(SIDE, seed=2)


@pytest.fixture(scope="module")
def fused(frames):
    return perceive_views([_view(frames[0], "front"), _view(frames[1], "side")])


def _graph(scene):
    return set(scene.touching), {obj.id: obj.on for obj in scene.objects if obj.on is not None}


def test_the_front_view_alone_misses_the_ball_behind_the_box(fused):
    front, side = fused.views
    assert "ball" not in front.ids and ("ball", "box") not in front.scene.touching
    assert ("ball", "box") in side.scene.touching


def test_two_views_recover_the_contact_hidden_from_one(fused):
    assert _graph(fused.scene) == ({("ball", "box"), ("ball", "table"), ("box", "table")},
                                   {"ball": "table", "box": "table"})


def test_the_fused_objects_join_the_clouds_of_both_views_in_the_world_frame(fused, frames):
    assert fused.ids == ("table", "box", "ball")  # left to right in the first view
    for index, frame in enumerate(frames):
        labels, truth = fused.point_labels[index], frame.labels.reshape(-1)
        assert labels.shape == truth.shape
        for name in ("box", "ball"):
            mine = labels == fused.ids.index(name)
            if mine.any():
                assert (truth[mine] == frame.names.index(name)).mean() > 0.95
    box_points = sum(int((labels == 1).sum()) for labels in fused.point_labels)
    assert len(fused.clouds["box"]) == box_points
    assert abs(np.median(fused.clouds["table"][:, 2])) < 0.005  # world frame: the table top is z = 0


def test_one_view_fused_is_that_view(frames):
    frame = frames[1]
    alone = perceive(frame.points_camera(), None, frame.camera.pose, frame.labels.reshape(-1),
                     dict(enumerate(frame.names)))
    fused = perceive_views([_view(frame, "side")])
    assert fused.ids == alone.ids and _graph(fused.scene) == _graph(alone.scene)
    assert np.array_equal(fused.point_labels[0], alone.point_labels)


@pytest.mark.parametrize("other, message", [
    (lambda: _frame(SMALL), "small: the frame is 320 x 240 pixels, front 640 x 480: the views must be frames of "
                            "one camera, of one size"),
    (lambda: _frame(BELOW), "below: the camera is below the table plane: a frame from the back of the table"),
    (lambda: _frame(WALL_CAMERA, WALL, table=None),
     "wall: no table in view: the dominant plane is tilted 90 degrees from level (at most 20)"),
])
def test_views_that_cannot_be_fused_are_one_line_errors_naming_the_view(frames, other, message):
    name = message.split(":")[0]
    with pytest.raises(CloudError, match=f"^{re.escape(message)}"):
        perceive_views([_view(frames[0], "front"), _view(other(), name)])


def test_views_whose_poses_disagree_on_the_table_are_refused(frames):
    moved = frames[1].camera.pose.copy()
    moved[2, 3] += 0.05
    with pytest.raises(CloudError, match="^side: its table lies 5.0 cm from the table of front .* the camera poses "
                                         "do not agree"):
        perceive_views([_view(frames[0], "front"), View(frames[1].points_camera(), moved, name="side")])


def test_a_pose_that_is_not_rigid_names_the_view(frames):
    scaled = frames[1].camera.pose @ np.diag([1.1, 1.1, 1.1, 1.0])
    with pytest.raises(CloudError, match="^side: camera pose: not a rigid transform"):
        perceive_views([_view(frames[0], "front"), View(frames[1].points_camera(), scaled, name="side")])


def afford(*args):
    """Run ``afford`` in a fresh process; return (exit code, stdout, stderr)."""
    done = subprocess.run([sys.executable, "-m", "reasoner.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT)
    return done.returncode, done.stdout, done.stderr


def _write(frame, directory, name):
    """Write ``frame``'s depth image, intrinsics and pose as NAME.png, NAME.json, NAME_pose.txt; return the three."""
    files = directory / f"{name}.png", directory / f"{name}.json", directory / f"{name}_pose.txt"
    write_depth_image(frame, files[0], files[1])
    np.savetxt(files[2], frame.camera.pose)
    return files


def _perceive_args(written):
    args = [depth for depth, _, _ in written]
    for depth, intrinsics, pose in written:
        args += ["--intrinsics", intrinsics, "--camera-pose", pose]
    return args


def test_afford_perceive_fuses_several_frames(tmp_path, frames):
    written = [_write(frames[0], tmp_path, "front"), _write(frames[1], tmp_path, "side")]
    code, out, err = afford("perceive", *_perceive_args(written), "--out", tmp_path / "scene.json",
                            "--plot", tmp_path / "scene.png")
    assert code == 0, err
    from reasoner.scene import read_scene

    scene = read_scene(tmp_path / "scene.json")
    touching, support = _graph(scene)
    assert len(scene.objects) == 4  # table, box, ball, and the hand the reasoner adds
    assert len(touching) == 3 and set(support.values()) == {"table"}  # the ball touches the box it is behind
    assert (tmp_path / "scene.npz").exists() and (tmp_path / "scene.png").stat().st_size > 10_000


def _scaled(tmp_path, frames):
    depth, intrinsics, pose = _write(frames[1], tmp_path, "scaled")
    np.savetxt(pose, frames[1].camera.pose @ np.diag([1.1, 1.1, 1.1, 1.0]))
    return depth, intrinsics, pose


def _empty(tmp_path, frames):
    empty = render(SHAPES, SIDE)
    empty.depth[:] = 0.0
    return _write(empty, tmp_path, "empty")


# Each bad input's second frame (written as NAME.png, NAME.json, NAME_pose.txt) and its message.
BAD_FRAMES = {
    "of another size": (lambda tmp_path, frames: _write(_frame(SMALL), tmp_path, "small"),
                        "the frame is 320 x 240 pixels, frame 1 ("),
    "pose not rigid": (_scaled, "camera pose: not a rigid transform"),
    "no table, a wall": (lambda tmp_path, frames: _write(_frame(WALL_CAMERA, WALL, table=None), tmp_path, "wall"),
                         "no table in view: the dominant plane is tilted 90 degrees from level"),
    "no table, a ball": (lambda tmp_path, frames: _write(_frame(CLOSE, BALL, table=None), tmp_path, "ball"),
                         "no table plane"),
    "empty depth image": (_empty, "the depth image has no valid (non-zero) pixel"),
    "from the back of the table": (lambda tmp_path, frames: _write(_frame(BELOW), tmp_path, "below"),
                                   "the camera is below the table plane: a frame from the back of the table"),
}


@pytest.mark.parametrize("bad", BAD_FRAMES, ids=list(BAD_FRAMES))
def test_a_bad_frame_is_one_line_naming_the_frame_exit_2_and_nothing_written(tmp_path, frames, bad):
    write, message = BAD_FRAMES[bad]
    front, second = _write(frames[0], tmp_path, "front"), write(tmp_path, frames)
    before = sorted(path.name for path in tmp_path.iterdir())
    code, out, err = afford("perceive", *_perceive_args([front, second]), "--out", tmp_path / "scene.json",
                            "--plot", tmp_path / "scene.png")
    assert code == 2 and out == "", err
    assert err.count("\n") == 1 and f"frame 2 ({second[0]}): " in err and message in err, err
    assert "Traceback" not in err
    assert sorted(path.name for path in tmp_path.iterdir()) == before


@pytest.mark.parametrize("poses, message", [
    (1, "--camera-pose: several frames need one camera pose each, in their order (2 frames, 1 poses)"),
    (0, "--camera-pose: several frames need one camera pose each, in their order (2 frames, 0 poses)"),
])
def test_several_frames_need_a_camera_pose_each(tmp_path, frames, poses, message):
    written = [_write(frames[0], tmp_path, "front"), _write(frames[1], tmp_path, "side")]
    args = [written[0][0], written[1][0], "--intrinsics", written[0][1]]
    for _, _, pose in written[:poses]:
        args += ["--camera-pose", pose]
    code, out, err = afford("perceive", *args, "--out", tmp_path / "scene.json")
    assert code == 2 and message in err and err.count("\n") == 1
    assert not (tmp_path / "scene.json").exists()


def test_of_several_views_the_count_of_objects_most_views_give_decides_and_of_ties_the_largest():
    from geometry.perception.fusion import _deciding_view

    assert _deciding_view([0, 1, 1]) == 1  # two views: one object in view 0, two in view 1 (view 0 merged them)
    assert _deciding_view([0, 1, 1, 2]) == 0  # three views: two say one object, one says two (view 1 split it)
    assert _deciding_view([0, 0, 1, 1, 2]) == 0  # two say two: the first of them


def _pieces(shapes, cut=None):
    """World points of ``shapes`` (no table) seen from FRONT, 2 mm noise: one piece per shape, or the one shape
    cut at height ``cut`` (m) into its lower and upper pieces."""
    frame = render(shapes, FRONT, table=None, noise=0.002, seed=3)
    points, labels = frame.points_world(), frame.labels.reshape(-1)
    if cut is None:
        return [points[labels == frame.names.index(shape.name)] for shape in shapes]
    mine = points[labels == frame.names.index(shapes[0].name)]
    return [mine[mine[:, 2] < cut], mine[mine[:, 2] >= cut]]


@pytest.mark.parametrize("shapes, cut, one", [
    ((Cylinder("can", (0.0, 0.0, 0.1), 0.04, 0.2),), 0.1, True),  # a smooth side cut across
    ((Box("box", (0.0, 0.0, 0.1), (0.16, 0.08, 0.2)),), 0.195, True),  # cut along the top's convex edge
    ((Box("box", (0.0, 0.0, 0.1), (0.16, 0.08, 0.2)), Sphere("ball", (0.0, 0.0, 0.25), 0.05)), None, False),
    ((Box("box", (0.0, 0.0, 0.05), (0.1, 0.1, 0.1)), Box("tall", (0.1, 0.0, 0.1), (0.1, 0.1, 0.2))), None, False),
    ((Box("box", (0.0, 0.0, 0.05), (0.1, 0.1, 0.1)), Box("far", (0.3, 0.0, 0.05), (0.1, 0.1, 0.1))), None, False),
], ids=["can cut across", "box cut along its edge", "ball on a box", "box beside a taller box", "apart"])
def test_on_a_tie_two_pieces_of_one_view_are_one_object_unless_they_meet_at_a_concave_crease(shapes, cut, one):
    from geometry.perception.fusion import FusionParams, _one_object

    a, b = _pieces(shapes, cut)
    assert len(a) > 200 and len(b) > 200
    assert _one_object(a, b, FRONT.pose[:3, 3], FusionParams()) is one
    assert _one_object(b, a, FRONT.pose[:3, 3], FusionParams()) is one
