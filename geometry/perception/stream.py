"""A stream of frames from one camera (a depth camera at 30 Hz) perceived as it comes: a frame whose depth did not
change since the last segmented frame reuses that segmentation, one whose depth changed in part of the image is
segmented anew in that part only, and the scene graph is reported only when it changes.

A pixel has changed when its depth moved more than ``depth_change`` (1 cm: five times the 2 mm noise of a
Kinect-class camera at 1 m) or it gained or lost its measurement. A frame with at most ``changed_share`` of its
pixels changed (noise, a flicker along an edge) reuses the last segmented frame's Perception, clouds and point
labels included. Otherwise, in a depth image (a View with its ``shape``) of the same camera pose, the changed
pixels less the specks (a morphological opening, 3 x 3: depth noise flickers single pixels along edges) are where
the scene changed (specks only: the frame reuses the segmentation too): the objects within ``near_pixels`` of
them, those pixels and the table around them (``part_margin``) are segmented anew and the other objects keep their
points (``geometry.perception.pipeline.perceive_in_part``), unless that part is more than ``part_share`` of the
frame.
Any other frame, and one whose camera pose differs, is segmented whole. Frames are compared with the last segmented
frame, not the last frame, so that a slow drift is seen. The scene graph is the object ids, touching and support
(``geometry.perception.pipeline.scene_graph``). Frames must be of one size (one camera); each error names the frame.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np
from scipy import ndimage

from geometry.arrays import point_array
from geometry.io.frames import check_pose, read_observation
from geometry.perception.fusion import View
from geometry.perception.pipeline import Perception, PerceptionParams, perceive, perceive_in_part, scene_graph
from reasoner.errors import CloudError


@dataclass(frozen=True)
class StreamParams:
    """When a frame reuses the last segmentation and when it is segmented in part (module docstring):
    ``depth_change`` m, ``changed_share`` of the pixels, ``near_pixels``, ``part_margin`` m, ``part_share`` of the
    frame's points."""

    depth_change: float = 0.01
    changed_share: float = 0.002
    near_pixels: int = 5
    part_margin: float = 0.1
    part_share: float = 0.5


@dataclass(frozen=True, eq=False)
class Update:
    """A change of the scene graph: the frame's ``index`` in the stream (0 the first) and ``name``, its
    ``perception``, how many frames of the stream were ``segmented`` up to it (the others reused the last
    segmentation) and how many of those were segmented only ``in_part``."""

    index: int
    name: str
    perception: Perception
    segmented: int
    in_part: int = 0


def perceive_stream(frames: Iterable[View], params: PerceptionParams = PerceptionParams(),
                    stream: StreamParams = StreamParams()) -> Iterator[Update]:
    """Perceive each of ``frames`` (View values: points in the camera frame, pose None or camera-to-world, an
    optional label source, the image shape of a depth image) in turn, reusing the last segmentation where the depth
    did not change (module docstring); yield an Update for the first frame and for each frame whose scene graph
    differs from the last reported one."""
    last: tuple[View, Perception] | None = None
    reported = None
    segmented = in_part = 0
    for index, frame in enumerate(frames):
        change = "whole" if last is None else _change(last[0], frame, stream)
        if change != "none":
            try:
                perception = None if change == "whole" else perceive_in_part(
                    frame.points, last[1], *change, frame.colors, frame.pose, frame.labels, frame.label_names,
                    name=frame.name, params=params, margin=stream.part_margin, max_share=stream.part_share)
                in_part += perception is not None
                if perception is None:
                    perception = perceive(frame.points, frame.colors, frame.pose, frame.labels, frame.label_names,
                                          name=frame.name, params=params)
            except CloudError as error:
                raise CloudError(f"{frame.name}: {error}") from None
            last = frame, perception
            segmented += 1
        graph = last[1].ids, scene_graph(last[1])
        if graph != reported:
            reported = graph
            yield Update(index, frame.name, last[1], segmented, in_part)


def _change(previous: View, frame: View, stream: StreamParams) -> str | tuple[np.ndarray, np.ndarray]:
    """How ``frame`` changed since ``previous`` (the last segmented frame; module docstring): "none" (reuse its
    segmentation), "whole" (segment the whole frame), or where it changed less the specks and the pixels within
    ``near_pixels`` of that ((N,) bool each: segment that part)."""
    changed = _changed_pixels(previous, frame, stream)
    if changed is None:
        return "whole"
    if changed.mean() <= stream.changed_share:
        return "none"
    if frame.shape is None or int(np.prod(frame.shape)) != len(changed):
        return "whole"  # a cloud, not a depth image: no pixels' neighbours
    square = np.ones((3, 3), dtype=bool)
    where = ndimage.binary_opening(changed.reshape(frame.shape), structure=square)
    if not where.any():
        return "none"  # specks only
    near = ndimage.binary_dilation(where, structure=square, iterations=stream.near_pixels)
    return where.reshape(-1), near.reshape(-1)


def _changed_pixels(previous: View, frame: View, stream: StreamParams) -> np.ndarray | None:
    """(N,) whether each pixel of ``frame`` changed since ``previous`` (the last segmented frame), or None when the
    camera pose differs; CloudError if it is not of the previous frame's size."""
    before, now = point_array(previous.points, previous.name), point_array(frame.points, frame.name)
    if len(now) != len(before):
        raise CloudError(f"{frame.name}: the frame has {len(now)} points, {previous.name} {len(before)}: a stream's "
                         "frames must be of one camera, of one size")
    poses = [check_pose(view.pose) for view in (previous, frame)]
    if (poses[0] is None) != (poses[1] is None) or (poses[0] is not None and not np.allclose(*poses)):
        return None
    depth_before, depth_now = before[:, 2], now[:, 2]
    measured = np.isfinite(depth_before), np.isfinite(depth_now)
    moved = np.abs(np.where(measured[0] & measured[1], depth_now - depth_before, 0.0)) > stream.depth_change
    return moved | (measured[0] != measured[1])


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
