"""A stream of frames from one camera (a depth camera at 30 Hz) perceived as it comes: a frame whose depth did not
change since the last segmented frame reuses that segmentation, and the scene graph is reported only when it
changes.

A pixel has changed when its depth moved more than ``depth_change`` (1 cm: five times the 2 mm noise of a
Kinect-class camera at 1 m) or it gained or lost its measurement. A frame with at most ``changed_share`` of its
pixels changed (noise, a flicker along an edge) reuses the last segmented frame's Perception, clouds and point
labels included; any other frame, or one whose camera pose differs, is segmented anew, the whole frame (the
segmentation does not run on part of a frame). Frames are compared with the last segmented frame, not the last
frame, so that a slow drift is seen. The scene graph is the object ids, touching and support
(``geometry.perception.pipeline.scene_graph``). Frames must be of one size (one camera); each error names the frame.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np

from geometry.arrays import point_array
from geometry.io.frames import check_pose, read_observation
from geometry.perception.fusion import View
from geometry.perception.pipeline import Perception, PerceptionParams, perceive, scene_graph
from reasoner.errors import CloudError


@dataclass(frozen=True)
class StreamParams:
    """When a frame reuses the last segmentation (module docstring): ``depth_change`` m, ``changed_share`` of the
    pixels."""

    depth_change: float = 0.01
    changed_share: float = 0.002


@dataclass(frozen=True, eq=False)
class Update:
    """A change of the scene graph: the frame's ``index`` in the stream (0 the first) and ``name``, its
    ``perception`` and how many frames of the stream were ``segmented`` up to it (the others reused the last
    segmentation)."""

    index: int
    name: str
    perception: Perception
    segmented: int


def perceive_stream(frames: Iterable[View], params: PerceptionParams = PerceptionParams(),
                    stream: StreamParams = StreamParams()) -> Iterator[Update]:
    """Perceive each of ``frames`` (View values: points in the camera frame, pose None or camera-to-world, an
    optional label source) in turn, reusing the last segmentation where the depth did not change (module
    docstring); yield an Update for the first frame and for each frame whose scene graph differs from the last
    reported one."""
    last: tuple[View, Perception] | None = None
    reported = None
    segmented = 0
    for index, frame in enumerate(frames):
        if last is None or _changed(last[0], frame, stream):
            try:
                last = frame, perceive(frame.points, frame.colors, frame.pose, frame.labels, frame.label_names,
                                       name=frame.name, params=params)
            except CloudError as error:
                raise CloudError(f"{frame.name}: {error}") from None
            segmented += 1
        graph = last[1].ids, scene_graph(last[1])
        if graph != reported:
            reported = graph
            yield Update(index, frame.name, last[1], segmented)


def _changed(previous: View, frame: View, stream: StreamParams) -> bool:
    """Whether ``frame`` must be segmented anew rather than reuse the segmentation of ``previous`` (the last
    segmented frame): its camera pose differs, or more than ``changed_share`` of its pixels changed; CloudError if
    it is not of the previous frame's size."""
    before, now = point_array(previous.points, previous.name), point_array(frame.points, frame.name)
    if len(now) != len(before):
        raise CloudError(f"{frame.name}: the frame has {len(now)} points, {previous.name} {len(before)}: a stream's "
                         "frames must be of one camera, of one size")
    poses = [check_pose(view.pose) for view in (previous, frame)]
    if (poses[0] is None) != (poses[1] is None) or (poses[0] is not None and not np.allclose(*poses)):
        return True
    depth_before, depth_now = before[:, 2], now[:, 2]
    measured = np.isfinite(depth_before), np.isfinite(depth_now)
    moved = np.abs(np.where(measured[0] & measured[1], depth_now - depth_before, 0.0)) > stream.depth_change
    return float(np.mean(moved | (measured[0] != measured[1]))) > stream.changed_share


def watched_frames(directory: str | Path, camera_pose=None, intrinsics: str | Path | None = None,
                   depth_scale: float = 1000.0, idle: float | None = None, poll: float = 0.01) -> Iterator[View]:
    """The depth images (``.png``, see ``read_observation``) that are or appear in ``directory``, each read once,
    in name order as they appear, as Views named by their file; stop after ``idle`` seconds with no new frame (None:
    never). A frame must appear whole: write it under a hidden name (``.NAME.png``, skipped) or one not ending in
    ``.png``, then rename it (a rename is atomic)."""
    folder = Path(directory)
    if not folder.is_dir():
        raise CloudError(f"{directory}: --watch needs a directory of depth images, and this is not one")
    pose = check_pose(camera_pose)
    seen: set[str] = set()
    last_new = time.monotonic()
    while idle is None or time.monotonic() - last_new <= idle:
        new = sorted(path for path in folder.iterdir() if path.suffix.lower() == ".png" and path.name not in seen
                     and not path.name.startswith("."))
        for path in new:
            seen.add(path.name)
            observation = read_observation(path, pose, intrinsics, depth_scale=depth_scale)  # errors name the file
            yield View(observation.points, pose, shape=observation.shape, name=str(path))
            last_new = time.monotonic()
        if not new:
            time.sleep(poll)
