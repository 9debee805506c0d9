"""Perception: from one RGB-D frame or point cloud to a scene in the reasoner's JSON format, with each object's points.

Steps 1 to 3 of the paper's Fig. 5: supervoxels and LCCP segmentation (``geometry.perception.supervoxels``,
``geometry.perception.lccp``) in the camera frame, the dominant plane by RANSAC (``geometry.perception.table_plane``),
then the step after LCCP that splits the table from the objects, splits objects LCCP joined through a weak link and
gives the objects' feet (the strips along their base) back to them (``geometry.perception.tabletop``,
``geometry.perception.weak_links``), then, when the frame has colours, the objects told apart by colour
(``geometry.perception.colours``), then touching and support (``geometry.perception.contacts``).

Frames: segmentation runs in the camera frame (camera at the origin, open3d's axes: x right, y down, z forward).
Without a camera pose everything, the output clouds included, is in the camera frame. With a camera pose (4 x 4,
camera-to-world), cloud files (PLY, PCD, labelled .npz) are taken to be in the world frame and are moved into the
camera frame for segmentation; depth images are in the camera frame by nature; the output clouds are in the world
frame. Gravity is minus the table plane's normal unless ``gravity`` is given (in the output frame).

Object ids are ``segment_1``, ``segment_2``, ... numbered left to right in the image, and ``table``, unless a
label source is given: one integer label per input point (per pixel for a depth image; negative means unknown)
and optionally a mapping from label to name; each segment then takes its points' majority label's name.

Points in no supervoxel (isolated voxels, voxels no supervoxel reached), in an isolated piece of at most
``table.min_segment_size`` supervoxels, or in a segment of fewer than ``min_object_points`` points are left out of
every object."""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Mapping

import numpy as np

from geometry.arrays import box_corners, finite_rows, in_box, point_array, unit_vector
from geometry.io.frames import Observation, check_pose, read_label_source, read_observation
from geometry.perception.colours import ColourParams, split_by_colour
from geometry.perception.contacts import DEFAULT_SENSOR_NOISE, DEFAULT_TABLE_DISTANCE, contacts, default_touch_distance
from geometry.perception.lccp import LCCPParams, convex_connections, lccp
from geometry.perception.naming import object_names
from geometry.perception.supervoxels import SupervoxelParams, supervoxels
from geometry.perception.table_plane import DEFAULT_ITERATIONS, Plane, ransac_plane
from geometry.perception.tabletop import TabletopParams, split_table
from geometry.perception.weak_links import WeakLinkParams
from reasoner.errors import CloudError
from reasoner.scene import Scene, SceneObject, make_scene


@dataclass(frozen=True)
class PerceptionParams:
    """Parameters of the whole pipeline; lengths in metres.

    LCCP runs with Stein et al.'s sanity criterion on (PCL's default is off): without it, boxes resting on the
    table join the table, in PCL as here. Segments of at most ``min_segment_size`` = 2 supervoxels are merged into
    their largest neighbour (PCL's default 0 leaves the one- or two-supervoxel fragments that a convex edge seen at
    a grazing angle can split off). ``table`` holds the table split and foot merging after LCCP
    (``geometry.perception.tabletop``: ``plane_distance``, also RANSAC's inlier distance, ``table_fraction``, ``table_angle``,
    ``foot_height``, ``foot_quantile``, ``flat_top_fraction``, ``flat_top_size``, ``min_segment_size``),
    ``weak_links`` the weak-link split (``geometry.perception.weak_links``), ``colour`` the split of objects by
    colour when the frame has colours (``geometry.perception.colours``; None: off). ``touch_distance`` None means
    ``voxel_resolution + 3 * sensor_noise``.
    """

    supervoxels: SupervoxelParams = field(default_factory=SupervoxelParams)
    lccp: LCCPParams = field(default_factory=lambda: LCCPParams(use_sanity_criterion=True, min_segment_size=2))
    table: TabletopParams = field(default_factory=TabletopParams)
    weak_links: WeakLinkParams = field(default_factory=WeakLinkParams)
    colour: ColourParams | None = field(default_factory=ColourParams)
    plane_iterations: int = DEFAULT_ITERATIONS
    min_object_points: int = 50
    sensor_noise: float = DEFAULT_SENSOR_NOISE
    touch_distance: float | None = None
    table_distance: float = DEFAULT_TABLE_DISTANCE
    seed: int = 0

    @property
    def touching_threshold(self) -> float:
        """The touching distance in use (m)."""
        if self.touch_distance is not None:
            return self.touch_distance
        return default_touch_distance(self.supervoxels.voxel_resolution, self.sensor_noise)


@dataclass(frozen=True, eq=False)
class Perception:
    """The result: the ``scene`` (the reasoner's Scene, checked as any scene file is; without clouds), ``clouds``
    {id: (n, 3) points} in the output frame, ``point_labels`` (N,) index into ``ids`` per input point (-1: in no
    object), the table ``plane`` in the output frame, ``up`` (unit, output frame), the seconds spent in each
    stage, and the share of the frame's points segmented (less than 1 when only a part was: ``perceive_in_part``)."""

    scene: Scene
    clouds: dict[str, np.ndarray]
    ids: tuple[str, ...]
    point_labels: np.ndarray
    plane: Plane
    up: np.ndarray
    timings: dict[str, float]
    segmented_share: float = 1.0


def scene_graph(result: Perception) -> tuple[set[tuple[str, str]], dict[str, str]]:
    """The whole touching graph of ``result`` (sorted pairs, supports included) and its supports {object: the object
    it is on}."""
    support = {obj.id: obj.on for obj in result.scene.objects if obj.on is not None}
    return set(result.scene.touching), support


def perceive(points: np.ndarray, colors: np.ndarray | None = None, camera_pose=None,
             labels: np.ndarray | None = None, label_names: Mapping[int, str] | None = None,
             gravity=None, name: str = "scene", params: PerceptionParams = PerceptionParams()) -> Perception:
    """Segment ``points`` (N, 3, camera frame, metres; NaN rows skipped) into objects and build the scene graph.

    ``camera_pose`` (4 x 4, camera-to-world) puts the output in the world frame; ``labels`` (N,) and
    ``label_names`` are the optional label source; ``gravity`` (3,, output frame, any length) overrides minus the
    table normal."""
    timings: dict[str, float] = {}
    pose = check_pose(camera_pose)
    points = point_array(points, "perceive")
    if not finite_rows(points).any():
        raise CloudError("perceive: the cloud has no finite point (all NaN or infinite)")
    if labels is not None:
        labels = np.asarray(labels).reshape(-1)
        if len(labels) != len(points) or not np.issubdtype(labels.dtype, np.integer):
            raise CloudError(f"labels: expected one integer per point ({len(points)}), got {labels.shape} "
                             f"of {labels.dtype}")
    up = None if gravity is None else -unit_vector(gravity, "gravity")
    segment, camera_plane = _segment(points, colors, params, timings)

    start = time.perf_counter()
    point_group = _by_colour(points, colors, object_groups(points, segment, params.min_object_points),
                             camera_plane, params)
    plane = camera_plane if pose is None else camera_plane.transformed(pose)
    up = np.asarray(plane.normal) if up is None else up
    return scene_of_groups(points, point_group, labels, label_names, plane, up, name, params, timings, start, pose)


def perceive_in_part(points: np.ndarray, previous: Perception, changed: np.ndarray, near: np.ndarray | None = None,
                     colors: np.ndarray | None = None, camera_pose=None, labels: np.ndarray | None = None,
                     label_names: Mapping[int, str] | None = None, name: str = "scene",
                     params: PerceptionParams = PerceptionParams(), margin: float = 0.1,
                     max_share: float = 0.5) -> Perception | None:
    """The Perception of ``points`` (N, 3, camera frame) segmented anew only where they changed since ``previous``
    (the Perception of the same camera's frame of the same size and pose): the objects of ``previous`` with a point
    in ``near`` ((N,) bool, default ``changed``), the ``changed`` points ((N,) bool) and the table's and unassigned
    points within ``margin`` (m, camera frame, box-wise) of them; every other object keeps its points, and the
    table plane and ``up`` are kept; only the part's objects are split by colour. Touching and support are found
    afresh over all objects. None when that part
    holds more than ``max_share`` of the finite points or has no table in it (then segment the whole frame)."""
    start = time.perf_counter()
    timings: dict[str, float] = {}
    pose = check_pose(camera_pose)
    points = point_array(points, "perceive")
    before = previous.point_labels
    if len(before) != len(points) or len(changed) != len(points):
        raise CloudError(f"perceive in part: {len(points)} points, {len(before)} labelled before and {len(changed)} "
                         "change flags: one frame size is needed")
    near = changed if near is None else near
    renewed = np.setdiff1d(np.unique(before[near]), [-1, 0])
    part = changed | np.isin(before, renewed)
    finite = finite_rows(points)
    if not (part & finite).any():
        return None
    low, high = box_corners(points[part & finite])
    part |= finite & (before <= 0) & in_box(points, low - margin, high + margin)
    if (part & finite).sum() > max_share * finite.sum():
        return None
    camera_plane = previous.plane if pose is None else previous.plane.transformed(np.linalg.inv(pose))
    # The frame's extreme points too (keeping their labels from before): the voxel and seed grids are anchored at
    # the cloud's bounding box (PCL's octree corner), so the part is voxelised on the whole frame's grid.
    anchored = part.copy()
    indices = np.flatnonzero(finite)
    for axis in range(3):
        anchored[indices[np.argmin(points[indices, axis])]] = anchored[indices[np.argmax(points[indices, axis])]] = True
    try:
        segment, _ = _segment(np.where(anchored[:, None], points, np.nan), colors, params, timings,
                              plane=camera_plane)
    except CloudError:
        return None
    merged = np.where(part, segment, -1)
    top = int(segment.max(initial=0)) + 1
    kept = ~part & (before > 0)
    merged[kept] = top + before[kept]  # the kept objects, numbered after the part's segments
    merged[~part & (before == 0)] = 0
    group_start = time.perf_counter()
    timings["part"] = group_start - start - sum(timings.values())  # choosing the part, merging the labels
    point_group = object_groups(points, merged, params.min_object_points)
    point_group = _by_colour(points, colors, point_group, camera_plane, params, only=np.unique(point_group[part]))
    result = scene_of_groups(points, point_group, labels, label_names, previous.plane, previous.up, name, params,
                             timings, group_start, pose)
    return replace(result, segmented_share=float((part & finite).sum() / finite.sum()))


def scene_of_groups(points: np.ndarray, point_group: np.ndarray, labels: np.ndarray | None,
                    label_names: Mapping[int, str] | None, plane: Plane, up: np.ndarray, name: str,
                    params: PerceptionParams, timings: dict[str, float], start: float,
                    pose: np.ndarray | None = None) -> Perception:
    """The Perception of ``points`` (N, 3) grouped into the table and the objects (``point_group``: (N,) the group
    of each point, 0 the table, 1, 2, ... the objects, -1 none, as ``object_groups`` gives it): names from the label
    source, clouds, touching and support along ``up`` over ``plane`` (both in the output frame). The points are in
    the output frame, or in the camera frame with ``pose`` (4 x 4, camera to output frame), which moves only the
    points of a group; ``start`` is when the grouping began (perf_counter)."""
    count = int(point_group.max(initial=0)) + 1
    ids, object_labels = object_names(point_group, count, labels, label_names)
    sizes = np.bincount(point_group + 1, minlength=count + 1)
    # The clouds from one sort of the groups rather than a pass over the points each; the points of no group sort
    # first and are left out before the points are moved.
    order = np.argsort(point_group.astype(np.int16 if count < 2**15 else np.int64), kind="stable")
    grouped = points[order[sizes[0]:]]
    if pose is not None:
        grouped = grouped @ pose[:3, :3].T + pose[:3, 3]
    ends = np.cumsum(sizes[1:])
    clouds = {ids[i]: grouped[ends[i] - sizes[i + 1]:ends[i]] for i in range(count)}
    timings["objects"] = time.perf_counter() - start

    start = time.perf_counter()
    graph = contacts(clouds, up, table=ids[0], plane=plane, touch_distance=params.touching_threshold,
                     table_distance=params.table_distance, sensor_noise=params.sensor_noise,
                     raised=params.table.plane_distance)
    timings["contacts"] = time.perf_counter() - start
    # the table last, as a scene file lists the objects before what they stand on
    order = list(range(1, len(ids))) + [0]
    objects = [SceneObject(ids[i], object_labels[i], graph.support.get(ids[i])) for i in order]
    scene = make_scene(name, objects, graph.touching, source="perceive")
    return Perception(scene=scene, clouds=clouds, ids=tuple(ids), point_labels=point_group, plane=plane, up=up,
                      timings=timings)


def _segment(points: np.ndarray, colors: np.ndarray | None, params: PerceptionParams,
             timings: dict[str, float], plane: Plane | None = None) -> tuple[np.ndarray, Plane]:
    """Supervoxels, LCCP, the table plane (``plane`` when given: camera frame) and the table split of ``points``
    (camera frame): the object of each point (0 the table, 1, 2 ... the objects, -1 none) and the table plane in
    the camera frame; each stage's seconds go into ``timings``."""
    sv_params = params.supervoxels
    start = time.perf_counter()
    sv = supervoxels(points, colors, sv_params)
    timings["supervoxels"] = time.perf_counter() - start

    start = time.perf_counter()
    convex = convex_connections(sv, sv_params.voxel_resolution, sv_params.seed_resolution, params.lccp)
    segment_of_sv = lccp(sv, sv_params.voxel_resolution, sv_params.seed_resolution, params.lccp, convex=convex)
    timings["lccp"] = time.perf_counter() - start

    start = time.perf_counter()
    camera_plane = table_plane(sv, params) if plane is None else plane
    timings["plane"] = time.perf_counter() - start

    start = time.perf_counter()
    object_of_voxel = split_table(sv, segment_of_sv, camera_plane, sv_params.voxel_resolution, params.table,
                                  convex, params.weak_links)
    timings["tabletop"] = time.perf_counter() - start
    return np.append(object_of_voxel, -1)[sv.voxel_of_point], camera_plane


def object_groups(points: np.ndarray, segment: np.ndarray, min_points: int) -> np.ndarray:
    """(N,) the group of each point: 0 the table (segment 0), then 1, 2, ... each segment of at least ``min_points``
    points, left to right in the image (by the direction's x/z in the camera frame, then y/z), -1 none (one label
    array, not a full-frame mask per object)."""
    counts = np.bincount(segment[segment >= 0], minlength=int(segment.max()) + 1)
    objects = [s for s in np.flatnonzero(counts >= min_points) if s != 0]
    # One pass for all the centres, not one per object; the unlabelled points (-1, perhaps NaN) go to bin 0, unused.
    sums = [np.bincount(segment + 1, weights=points[:, axis], minlength=len(counts) + 1) for axis in range(3)]
    centres = {s: np.array([total[s + 1] for total in sums]) / counts[s] for s in objects}
    objects.sort(key=lambda s: (centres[s][0] / centres[s][2], centres[s][1] / centres[s][2]))
    group_of_segment = np.full(len(counts) + 1, -1)  # indexed by segment + 1 (-1, no segment, first)
    group_of_segment[1] = 0
    group_of_segment[np.asarray(objects, dtype=int) + 1] = np.arange(1, len(objects) + 1)
    return group_of_segment[segment + 1]


def _by_colour(points: np.ndarray, colors: np.ndarray | None, point_group: np.ndarray, camera_plane: Plane,
               params: PerceptionParams, only: np.ndarray | None = None) -> np.ndarray:
    """``point_group`` with its objects (or the groups ``only``) split by colour (``geometry.perception.colours``)
    and numbered again, when the frame has colours and the split is on; the points and ``camera_plane`` in the
    camera frame."""
    if colors is None or params.colour is None:
        return point_group
    split = split_by_colour(points, colors, point_group, camera_plane, params.colour, only)
    return object_groups(points, split, params.min_object_points)


def table_plane(sv, params: PerceptionParams) -> Plane:
    """The table plane (camera frame): RANSAC on the voxel centroids, which is as good as on the points and many
    times faster."""
    voxels = sv.voxel_centroids
    if len(voxels) < 3:
        raise CloudError("no table plane: fewer than three voxels")
    plane, _ = ransac_plane(voxels, params.table.plane_distance, params.plane_iterations, seed=params.seed)
    return plane


def perceive_file(path: str | Path, camera_pose=None, labels: str | Path | None = None,
                  label_names: str | Path | None = None, intrinsics: str | Path | None = None,
                  color: str | Path | None = None, depth_scale: float = 1000.0,
                  params: PerceptionParams = PerceptionParams()) -> tuple[Perception, Observation]:
    """Read an input file (see ``read_observation``) and optional label source, then ``perceive`` it."""
    start = time.perf_counter()
    observation = read_observation(path, camera_pose, intrinsics, color, depth_scale)
    label_array = names = None
    if labels is not None:
        label_array, names = read_label_source(labels, len(observation.points), label_names)
    elapsed = time.perf_counter() - start
    result = perceive(observation.points, observation.colors, camera_pose, label_array, names,
                      name=Path(path).stem, params=params)
    result.timings["read"] = elapsed
    return result, observation
