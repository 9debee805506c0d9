"""A stream of frames from one camera (``geometry.perception.stream``, ``afford perceive --watch DIR``): a frame
whose depth did not change reuses the last segmentation, the scene graph is reported only when it changes, and bad
input is a one-line error naming the frame."""

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import ROOT
from geometry.perception.fusion import View
from geometry.perception.pipeline import perceive, perceive_in_part
from geometry.perception.stream import perceive_stream
from geometry.synthetic.raycast import Box, Camera, Sphere, look_at, render, write_depth_image
from reasoner.errors import CloudError

CAMERA = Camera(pose=look_at((0.0, -0.8, 0.6), (0.05, 0.0, 0.05)))
BOX = Box("box", (0.0, 0.0, 0.075), (0.14, 0.14, 0.15))
APART = (BOX, Sphere("ball", (0.25, 0.0, 0.05), 0.05))  # the ball on the table beside the box
MOVED = (BOX, Sphere("ball", (0.28, 0.05, 0.05), 0.05))  # the ball rolled on: new depth, the same graph
ON_BOX = (BOX, Sphere("ball", (0.0, 0.0, 0.2), 0.05))  # the ball put on the box
SMALL = Camera(pose=CAMERA.pose, width=320, height=240, fx=262.5, fy=262.5, cx=159.5, cy=119.5)


def _frame(shapes, seed, camera=CAMERA):
    return render(shapes, camera, noise=0.002, seed=seed)


def _view(frame, name):
    return View(frame.points_camera(), frame.camera.pose, labels=frame.labels.reshape(-1),
                label_names=dict(enumerate(frame.names)), shape=frame.depth.shape, name=name)


def _graph(scene):
    return set(scene.touching), {obj.id: obj.on for obj in scene.objects if obj.on is not None}


APART_GRAPH = ({("ball", "table"), ("box", "table")}, {"ball": "table", "box": "table"})
ON_BOX_GRAPH = ({("ball", "box"), ("box", "table")}, {"ball": "box", "box": "table"})


def test_frames_whose_depth_did_not_change_reuse_the_segmentation_and_are_not_reported():
    shots = [_frame(APART, 1), _frame(APART, 2), _frame(APART, 3), _frame(ON_BOX, 4), _frame(ON_BOX, 5)]
    updates = list(perceive_stream(_view(shot, f"f{i}") for i, shot in enumerate(shots)))
    assert [(u.index, u.name) for u in updates] == [(0, "f0"), (3, "f3")]
    assert [_graph(u.perception.scene) for u in updates] == [APART_GRAPH, ON_BOX_GRAPH]
    assert [u.segmented for u in updates] == [1, 2]  # frames 1 and 2 (noise only) reused frame 0's segmentation


def test_a_frame_whose_depth_changed_is_segmented_but_reported_only_if_its_graph_changed():
    shots = [_frame(APART, 1), _frame(MOVED, 2), _frame(MOVED, 3), _frame(ON_BOX, 4)]
    updates = list(perceive_stream(_view(shot, f"f{i}") for i, shot in enumerate(shots)))
    assert [u.index for u in updates] == [0, 3]  # the ball rolled in frame 1: segmented, the same graph
    assert updates[1].segmented == 3  # frames 0, 1 and 3; frame 2 reused frame 1's
    assert _graph(updates[1].perception.scene) == ON_BOX_GRAPH


CRATE = Box("crate", (-0.3, 0.15, 0.05), (0.1, 0.1, 0.1))  # far from the box and the ball: it stays as it was


def test_a_frame_changed_in_part_is_segmented_there_and_the_other_objects_keep_their_points():
    """The ball put on the box: only the box, the ball and the table around them are segmented anew; the crate
    keeps its pixels from the first frame, and the graph is the one of segmenting the whole frame."""
    shots = [_frame((*APART, CRATE), 1), _frame((*APART, CRATE), 2), _frame((*ON_BOX, CRATE), 3)]
    views = [_view(shot, f"f{i}") for i, shot in enumerate(shots)]
    updates = list(perceive_stream(views))
    assert [(u.index, u.segmented, u.in_part) for u in updates] == [(0, 1, 0), (2, 2, 1)]
    first, last = updates[0].perception, updates[1].perception
    whole = perceive(views[2].points, None, views[2].pose, views[2].labels, views[2].label_names)
    assert _graph(last.scene) == _graph(whole.scene) == (ON_BOX_GRAPH[0] | {("crate", "table")},
                                                         {**ON_BOX_GRAPH[1], "crate": "table"})
    crate = [np.flatnonzero(p.point_labels == p.ids.index("crate")) for p in (first, last)]
    assert np.array_equal(*crate) and len(crate[0]) > 1000
    assert 0.05 < last.segmented_share < 0.5 and first.segmented_share == 1.0


def test_a_change_too_large_or_without_image_shape_is_segmented_whole():
    shots = [_frame((*APART, CRATE), 1), _frame((*ON_BOX, CRATE), 3)]
    views = [_view(shot, f"f{i}") for i, shot in enumerate(shots)]
    clouds = [View(view.points, view.pose, labels=view.labels, label_names=view.label_names, name=view.name)
              for view in views]  # no image shape: no pixels' neighbours to find the changed part by
    updates = list(perceive_stream(clouds))
    assert [(u.segmented, u.in_part) for u in updates] == [(1, 0), (2, 0)]
    assert _graph(updates[1].perception.scene)[1] == {**ON_BOX_GRAPH[1], "crate": "table"}
    first = updates[0].perception
    changed = np.abs(np.nan_to_num(views[1].points[:, 2] - views[0].points[:, 2])) > 0.01
    assert perceive_in_part(views[1].points, first, changed, camera_pose=views[1].pose, max_share=0.01) is None


def test_a_moved_camera_is_segmented_anew():
    shot = _frame(APART, 1)
    moved = shot.camera.pose.copy()
    moved[0, 3] += 0.001  # the same depth, another pose: the world-frame output moves with it
    views = [_view(shot, "f0"), View(shot.points_camera(), moved, name="f1"), _view(_frame(ON_BOX, 2), "f2")]
    assert list(perceive_stream(views))[-1].segmented == 3


def test_a_frame_of_another_size_names_the_frame():
    views = [_view(_frame(APART, 1), "f0"), _view(_frame(APART, 2, SMALL), "f1")]
    with pytest.raises(CloudError, match=r"^f1: the frame has 76800 points, f0 307200: a stream's frames must be "
                                         "of one camera, of one size$"):
        list(perceive_stream(views))


def _write(frame, directory, name):
    """Write ``frame`` as DIRECTORY/NAME.png whole (as a hidden file first, then renamed, as a camera should)."""
    part = directory / f".{name}.png"
    write_depth_image(frame, part)
    os.replace(part, directory / f"{name}.png")


def _watch(directory, *options):
    return subprocess.Popen([sys.executable, "-m", "reasoner.cli", "perceive", "--watch", str(directory), *options],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_afford_perceive_watch_prints_the_graph_when_it_changes_and_reads_frames_as_they_appear(tmp_path):
    frames_dir, pose = tmp_path / "frames", tmp_path / "pose.txt"
    frames_dir.mkdir()
    np.savetxt(pose, CAMERA.pose)
    _write(_frame(APART, 1), frames_dir, "000")
    _write(_frame(APART, 2), frames_dir, "001")
    later = _frame(ON_BOX, 3)
    watching = _watch(frames_dir, "--camera-pose", pose, "--idle", "3")
    first = json.loads(watching.stdout.readline())  # frame 000's graph: the process is watching now
    time.sleep(0.5)
    _write(later, frames_dir, "002")
    rest, err = watching.communicate(timeout=120)
    assert watching.returncode == 0, err
    lines = [first] + [json.loads(line) for line in rest.splitlines()]
    assert [line["frame"] for line in lines] == [str(frames_dir / "000.png"), str(frames_dir / "002.png")]
    on = [{obj["id"]: obj["on"] for obj in line["objects"] if obj.get("on")} for line in lines]
    assert len(on[0]) == 2 and set(on[0].values()) == {"table"}  # the box and the ball on the table
    (lower,) = [obj for obj, under in on[1].items() if under == "table"]  # then only the box is, the ball is on it
    assert len(on[1]) == 2 and set(on[1].values()) == {"table", lower}
    assert sorted(path.name for path in tmp_path.iterdir()) == ["frames", "pose.txt"]  # nothing written


@pytest.mark.parametrize("options, message", [
    (["INPUT.png"], "--watch: not with INPUT"),
    (["--out", "scene.json"], "--watch: not with --out"),
    (["--labels", "labels.npy"], "--watch: not with --labels"),
    (["--store", "store"], "--watch: not with --store"),
    (["--idle", "-1"], "--idle: expected a number of seconds, at least 0, got -1.0"),
])
def test_afford_perceive_watch_refuses_what_is_not_for_a_stream(tmp_path, options, message):
    watching = _watch(tmp_path, *options)
    out, err = watching.communicate(timeout=60)
    assert watching.returncode == 2 and out == "" and err.count("\n") == 1 and message in err, err
    assert list(tmp_path.iterdir()) == []


def test_afford_perceive_watch_names_a_bad_frame_or_directory(tmp_path):
    empty = _frame(APART, 1)
    empty.depth[:] = 0.0
    _write(empty, tmp_path, "000")
    for directory, message in ((tmp_path, f"{tmp_path / '000.png'}: the depth image has no valid (non-zero) pixel"),
                               (tmp_path / "none", "none: --watch needs a directory of depth images")):
        watching = _watch(directory, "--idle", "1")
        out, err = watching.communicate(timeout=60)
        assert watching.returncode == 2 and out == "" and err.count("\n") == 1 and message in err, err
    assert sorted(path.name for path in tmp_path.iterdir()) == ["000.png"]


def test_afford_perceive_needs_an_input_or_watch():
    done = subprocess.run([sys.executable, "-m", "reasoner.cli", "perceive"], capture_output=True, text=True,
                          cwd=ROOT)
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert "perceive: give an INPUT (a cloud, a depth image, or several views of one table) or --watch DIR" in done.stderr
