"""Perception scored against the simulator's truth: a rendered frame of a settled simulation, perceived as a robot
would perceive it, compared object by object (voxel IoU), pair by pair (touching precision and recall) and support
by support, with each failure named by its kind (merged, split, missed, touching missed or invented, wrong support).

World frame, metres. The truth is pybullet's contact graph of the settled world (sim.world.contacts) and the
simulator's segmentation mask; the perceived objects are named by that mask (``afford perceive --labels``), so a
perceived object is the true object whose pixels it mostly holds, and a merged or split object shows as such.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

#: Voxel edge (m) of the IoU: the supervoxels' voxel resolution.
IOU_VOXEL = 0.0075
#: An object is found when its voxel IoU is at least this (issue 12's bar).
GOOD_IOU = 0.8
#: Share of a true object's pixels that a segment must hold to count in a merge or a split.
PART_SHARE = 0.2


@dataclass(frozen=True)
class FrameScore:
    """The score of one perceived frame: ``iou`` per true object, the true and perceived touching pairs (sorted,
    supports included) and supports, and the ``failures`` as (kind, what) pairs."""

    name: str
    iou: dict[str, float]
    true_touching: frozenset[tuple[str, str]]
    perceived_touching: frozenset[tuple[str, str]]
    true_support: dict[str, str]
    perceived_support: dict[str, str]
    failures: tuple[tuple[str, str], ...]
    seconds: float = field(default=0.0, compare=False)

    @property
    def touching_hits(self) -> int:
        """True touching pairs that perception found."""
        return len(self.true_touching & self.perceived_touching)

    @property
    def supports_right(self) -> int:
        """Objects whose perceived support is their true one."""
        return sum(self.perceived_support.get(obj) == support for obj, support in self.true_support.items())

    @property
    def correct(self) -> bool:
        """Whether the whole scene graph is right and every object found (IoU at least GOOD_IOU)."""
        return (self.true_touching == self.perceived_touching and self.true_support == self.perceived_support
                and all(value >= GOOD_IOU for value in self.iou.values()))


def voxel_keys(points: np.ndarray, voxel: float = IOU_VOXEL) -> set[tuple[int, int, int]]:
    """The voxels (integer cells of ``voxel`` metres, world grid) that ``points`` (N, 3, metres) occupy."""
    finite = points[np.isfinite(points).all(axis=1)]
    return set(map(tuple, np.floor(finite / voxel).astype(np.int64)))


def object_ious(points: np.ndarray, true_labels: np.ndarray, true_names: tuple[str, ...],
                perceived_labels: np.ndarray, perceived_ids: tuple[str, ...]) -> dict[str, float]:
    """Per true object (``true_names``, the table excepted), the voxel IoU of its points (``true_labels`` per point,
    -1 none) with the perceived object of the same id (``perceived_labels`` per point into ``perceived_ids``)."""
    result = {}
    for index, name in enumerate(true_names):
        if name == "table":
            continue
        truth = voxel_keys(points[true_labels == index])
        mine = voxel_keys(points[perceived_labels == perceived_ids.index(name)]) if name in perceived_ids else set()
        union = truth | mine
        result[name] = len(truth & mine) / len(union) if union else 1.0
    return result


def part_failures(true_labels: np.ndarray, true_names: tuple[str, ...], perceived_labels: np.ndarray,
                  perceived_ids: tuple[str, ...]) -> list[tuple[str, str]]:
    """Merges (a segment holding a good share of two true objects) and splits (a true object a good share of which
    lies in each of two segments), from the pixels' true and perceived labels."""
    known = (true_labels >= 0) & (perceived_labels >= 0)
    pairs, counts = np.unique(np.column_stack([true_labels[known], perceived_labels[known]]), axis=0,
                              return_counts=True)
    sizes = np.bincount(true_labels[true_labels >= 0], minlength=len(true_names))
    strong = [(int(t), int(s)) for (t, s), count in zip(pairs, counts) if count >= PART_SHARE * sizes[t]]
    failures = []
    for segment in sorted({s for _, s in strong}):
        held = sorted(true_names[t] for t, s in strong if s == segment and true_names[t] != "table")
        if len(held) > 1 or (held and perceived_ids[segment] == "table"):
            failures.append(("merged", " + ".join(held + (["table"] if perceived_ids[segment] == "table" else []))))
    for index, name in enumerate(true_names):
        parts = sorted({perceived_ids[s] for t, s in strong if t == index})
        if name != "table" and len(parts) > 1:
            failures.append(("split", f"{name} into {', '.join(parts)}"))
    return failures


def graph_failures(true_touching, perceived_touching, true_support: Mapping[str, str],
                   perceived_support: Mapping[str, str]) -> list[tuple[str, str]]:
    """The touching pairs perception missed or invented and the objects whose support it got wrong."""
    failures = [("touching missed", "-".join(pair)) for pair in sorted(true_touching - perceived_touching)]
    failures += [("touching invented", "-".join(pair)) for pair in sorted(perceived_touching - true_touching)]
    failures += [("wrong support", f"{obj} on {perceived_support.get(obj)} (is on {support})")
                 for obj, support in sorted(true_support.items()) if perceived_support.get(obj) != support]
    return failures


def score_frame(name: str, truth: dict, frame, perception) -> FrameScore:
    """Score ``perception`` (geometry.perception.pipeline.Perception of ``frame``, a sim.camera.Frame perceived
    with its labels) against ``truth`` (the reasoner's scene dict of the settled world, sim.world.contact_graph)."""
    return _score(name, truth, _world_points(frame), frame.labels.reshape(-1), frame.names, perception.point_labels,
                  perception.ids, perception.scene, sum(perception.timings.values()))


def score_views(name: str, truth: dict, frames, fusion) -> FrameScore:
    """Score ``fusion`` (geometry.perception.fusion.Fusion of ``frames``, sim.camera.Frame values of one world, each
    perceived with its labels) against ``truth``: the IoU and the merges and splits over the pixels of all frames."""
    return _score(name, truth, np.concatenate([_world_points(frame) for frame in frames]),
                  np.concatenate([frame.labels.reshape(-1) for frame in frames]), frames[0].names,
                  np.concatenate(fusion.point_labels), fusion.ids, fusion.scene, sum(fusion.timings.values()))


def _score(name: str, truth: dict, points: np.ndarray, true_labels: np.ndarray, true_names: tuple[str, ...],
           point_labels: np.ndarray, ids: tuple[str, ...], scene, seconds: float) -> FrameScore:
    """The FrameScore of the perceived ``scene`` whose objects ``ids`` hold the world ``points`` by
    ``point_labels``, against ``truth`` and the points' ``true_labels`` (index into ``true_names``)."""
    from reasoner.scene import scene_from_dict

    true_scene = scene_from_dict(truth)
    true_support = {obj.id: obj.on for obj in true_scene.objects if obj.on is not None}
    perceived_support = {obj.id: obj.on for obj in scene.objects if obj.on is not None}
    iou = object_ious(points, true_labels, true_names, point_labels, ids)
    failures = part_failures(true_labels, true_names, point_labels, ids)
    failures += [("missed", obj) for obj, value in sorted(iou.items()) if value < GOOD_IOU
                 and not any(obj in what for _, what in failures)]
    failures += graph_failures(true_scene.touching, scene.touching, true_support, perceived_support)
    return FrameScore(name, iou, true_scene.touching, scene.touching, true_support, perceived_support,
                      tuple(failures), seconds)


def camera_points(frame) -> np.ndarray:
    """The frame's pixels as camera-frame points (H * W, 3, metres, row-major), NaN where nothing is measured."""
    kinect, depth = frame.kinect, frame.depth
    v, u = np.mgrid[0:kinect.height, 0:kinect.width]
    z = np.where(depth > 0, depth, np.nan)
    return np.stack([(u - kinect.cx) / kinect.fx * z, (v - kinect.cy) / kinect.fy * z, z], -1).reshape(-1, 3)


def _world_points(frame) -> np.ndarray:
    """The frame's pixels as world points (H * W, 3, metres), NaN where nothing is measured."""
    return camera_points(frame) @ frame.pose[:3, :3].T + frame.pose[:3, 3]


def view_around(target: tuple[float, float, float], distance: float, elevation: float, azimuth: float):
    """A sim.world CameraView ``distance`` metres from ``target`` at ``elevation`` and ``azimuth`` degrees (azimuth
    0 along world +x, counter-clockwise seen from above), looking at the target."""
    from sim.world import CameraView

    e, a = math.radians(elevation), math.radians(azimuth)
    offset = (distance * math.cos(e) * math.cos(a), distance * math.cos(e) * math.sin(a), distance * math.sin(e))
    return CameraView(tuple(t + o for t, o in zip(target, offset)), target)
