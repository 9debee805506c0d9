"""Perception: from one RGB-D frame or point cloud to a scene in the reasoner's JSON format, with each object's points.

Steps 1 to 3 of the paper's Fig. 5: supervoxels and LCCP segmentation (``geometry.supervoxels``, ``geometry.lccp``)
in the camera frame, the dominant plane by RANSAC (``geometry.plane``), then the step after LCCP that splits the
table from the objects, splits objects LCCP joined through a weak link and gives the objects' feet (the strips
along their base) back to them (``geometry.tabletop``, ``geometry.weak_links``), then touching and support
(``geometry.contacts``).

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
every object.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from geometry.clouds import (CLOUD_SUFFIXES, check_file, load_npy, load_npz, name_list, quiet_open3d,
                             point_array, read_cloud_file, read_json, real_array)
from geometry.contacts import DEFAULT_SENSOR_NOISE, DEFAULT_TABLE_DISTANCE, contacts, default_touch_distance
from geometry.lccp import LCCPParams, convex_connections, lccp
from geometry.plane import DEFAULT_ITERATIONS, Plane, fit_plane
from geometry.supervoxels import SupervoxelParams, supervoxels
from geometry.tabletop import TabletopParams, split_table
from geometry.weak_links import WeakLinkParams
from reasoner.errors import CloudError

TABLE = "table"
_ID = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]*")
#: Largest deviation of a camera pose's rotation part R from orthonormal, per entry of R^T R - I. A pose written to
#: 4 decimals is off by up to 5e-5 per entry, which moves R^T R up to 2 * sqrt(3) * 5e-5 = 1.7e-4 from the identity;
#: 1e-3 allows for that and still rejects a scale off by more than 0.05 %.
RIGID_TOLERANCE = 1e-3


@dataclass(frozen=True)
class PerceptionParams:
    """Parameters of the whole pipeline; lengths in metres.

    LCCP runs with Stein et al.'s sanity criterion on (PCL's default is off): without it, boxes resting on the
    table join the table, in PCL as here. Segments of at most ``min_segment_size`` = 2 supervoxels are merged into
    their largest neighbour (PCL's default 0 leaves the one- or two-supervoxel fragments that a convex edge seen at
    a grazing angle can split off). ``table`` holds the table split and foot merging after LCCP
    (``geometry.tabletop``: ``plane_distance``, also RANSAC's inlier distance, ``table_fraction``, ``table_angle``,
    ``foot_height``, ``foot_quantile``, ``min_segment_size``), ``weak_links`` the weak-link split
    (``geometry.weak_links``). ``touch_distance`` None means ``voxel_resolution + 3 * sensor_noise``.
    """

    supervoxels: SupervoxelParams = field(default_factory=SupervoxelParams)
    lccp: LCCPParams = field(default_factory=lambda: LCCPParams(use_sanity_criterion=True, min_segment_size=2))
    table: TabletopParams = field(default_factory=TabletopParams)
    weak_links: WeakLinkParams = field(default_factory=WeakLinkParams)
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
class Observation:
    """An input frame: ``points`` (N, 3) in the camera frame (NaN rows where there is no measurement),
    ``colors`` (N, 3) 0-255 or None, ``shape`` (H, W) for a depth image (row-major points) or None."""

    points: np.ndarray
    colors: np.ndarray | None = None
    shape: tuple[int, int] | None = None


@dataclass(frozen=True, eq=False)
class Perception:
    """The result: the ``scene`` dict (reasoner format, without ``clouds``), ``clouds`` {id: (n, 3) points} in the
    output frame, ``point_labels`` (N,) index into ``ids`` per input point (-1: in no object), the table ``plane``
    in the output frame, ``up`` (unit, output frame) and the seconds spent in each stage."""

    scene: dict
    clouds: dict[str, np.ndarray]
    ids: tuple[str, ...]
    point_labels: np.ndarray
    plane: Plane
    up: np.ndarray
    timings: dict[str, float]


def scene_graph(result: Perception) -> tuple[set[tuple[str, str]], dict[str, str]]:
    """The whole touching graph of ``result`` (sorted pairs, the support pairs that ``scene["touching"]`` leaves out
    included) and its supports {object: the object it is on}."""
    support = {entry["id"]: entry["on"] for entry in result.scene["objects"] if "on" in entry}
    touching = {tuple(sorted(pair)) for pair in result.scene["touching"]} | {tuple(sorted(p)) for p in support.items()}
    return touching, support


def _pose(camera_pose) -> np.ndarray | None:
    """``camera_pose`` as a float (4, 4) array (None stays None), or CloudError unless it is a rigid transform."""
    if camera_pose is None:
        return None
    pose = real_array(camera_pose, "camera pose")
    if pose.shape != (4, 4):
        raise CloudError(f"camera pose: expected a 4 x 4 matrix, got shape {pose.shape}")
    if not np.isfinite(pose).all():
        raise CloudError("camera pose: the matrix has NaN or infinite values")
    rotation = pose[:3, :3]
    if not np.allclose(rotation.T @ rotation, np.eye(3), rtol=0, atol=RIGID_TOLERANCE) \
            or np.linalg.det(rotation) < 0 or not np.allclose(pose[3], [0, 0, 0, 1]):
        raise CloudError("camera pose: not a rigid transform (rotation part not orthonormal, or last row not 0 0 0 1)")
    return pose


def perceive(points: np.ndarray, colors: np.ndarray | None = None, camera_pose=None,
             labels: np.ndarray | None = None, label_names: Mapping[int, str] | None = None,
             gravity=None, name: str = "scene", params: PerceptionParams = PerceptionParams()) -> Perception:
    """Segment ``points`` (N, 3, camera frame, metres; NaN rows skipped) into objects and build the scene graph.

    ``camera_pose`` (camera-to-world) puts the output in the world frame; ``labels`` (N,) and ``label_names`` are
    the optional label source; ``gravity`` (output frame) overrides minus the table normal."""
    timings: dict[str, float] = {}
    pose = _pose(camera_pose)
    points = point_array(points, "perceive")
    finite = np.isfinite(points).all(axis=1)
    if not finite.any():
        raise CloudError("perceive: the cloud has no finite point (all NaN or infinite)")
    if labels is not None:
        labels = np.asarray(labels).reshape(-1)
        if len(labels) != len(points) or not np.issubdtype(labels.dtype, np.integer):
            raise CloudError(f"labels: expected one integer per point ({len(points)}), got {labels.shape} "
                             f"of {labels.dtype}")

    start = time.perf_counter()
    sv_params = params.supervoxels
    sv = supervoxels(points, colors, sv_params)
    timings["supervoxels"] = time.perf_counter() - start

    start = time.perf_counter()
    convex = convex_connections(sv, sv_params.voxel_resolution, sv_params.seed_resolution, params.lccp)
    segment_of_sv = lccp(sv, sv_params.voxel_resolution, sv_params.seed_resolution, params.lccp, convex=convex)
    timings["lccp"] = time.perf_counter() - start

    start = time.perf_counter()
    camera_plane = _plane(sv, params)
    timings["plane"] = time.perf_counter() - start

    start = time.perf_counter()
    object_of_voxel = split_table(sv, segment_of_sv, camera_plane, sv_params.voxel_resolution, params.table,
                                  convex, params.weak_links)
    segment = np.append(object_of_voxel, -1)[sv.voxel_of_point]
    timings["tabletop"] = time.perf_counter() - start

    start = time.perf_counter()
    in_table = segment == 0
    counts = np.bincount(segment[segment >= 0], minlength=int(object_of_voxel.max()) + 1)
    objects = [s for s in np.flatnonzero(counts >= params.min_object_points) if s != 0]
    # Left to right in the image: by the direction's x/z in the camera frame, then y/z.
    centres = {s: points[segment == s].mean(axis=0) for s in objects}
    objects.sort(key=lambda s: (centres[s][0] / centres[s][2], centres[s][1] / centres[s][2]))
    groups = [in_table] + [segment == s for s in objects]
    ids, object_labels = _names(groups, labels, label_names)
    point_labels = np.full(len(points), -1)
    for index, mask in enumerate(groups):
        point_labels[mask] = index
    out_points = points if pose is None else points @ pose[:3, :3].T + pose[:3, 3]
    clouds = {ids[i]: out_points[mask] for i, mask in enumerate(groups)}
    plane = camera_plane if pose is None else camera_plane.transformed(pose)
    timings["objects"] = time.perf_counter() - start

    start = time.perf_counter()
    if gravity is None:
        up = np.asarray(plane.normal)
    else:
        gravity = np.asarray(gravity, dtype=float)
        if gravity.shape != (3,) or not np.isfinite(gravity).all() or np.linalg.norm(gravity) == 0:
            raise CloudError("gravity: expected a non-zero 3-vector")
        up = -gravity / np.linalg.norm(gravity)
    graph = contacts(clouds, up, table=ids[0], plane=plane, touch_distance=params.touching_threshold,
                     table_distance=params.table_distance)
    timings["contacts"] = time.perf_counter() - start

    entries = []
    for index, identifier in enumerate(ids):
        entry: dict = {"id": identifier}
        if object_labels[index] is not None:
            entry["label"] = object_labels[index]
        if identifier in graph.support:
            entry["on"] = graph.support[identifier]
        entries.append(entry)
    supported = {tuple(sorted((a, b))) for a, b in graph.support.items()}
    touching = [list(pair) for pair in graph.touching if pair not in supported]
    scene = {"name": name, "objects": entries[1:] + entries[:1], "touching": touching}
    return Perception(scene=scene, clouds=clouds, ids=tuple(ids), point_labels=point_labels, plane=plane, up=up,
                      timings=timings)


def _plane(sv, params: PerceptionParams) -> Plane:
    """The table plane (camera frame): RANSAC on the voxel centroids, which is as good as on the points and many
    times faster."""
    voxels = sv.voxel_centroids
    if len(voxels) < 3:
        raise CloudError("no table plane: fewer than three voxels")
    plane, _ = fit_plane(voxels, params.table.plane_distance, params.plane_iterations, seed=params.seed)
    return plane


def _names(groups: list[np.ndarray], labels: np.ndarray | None,
           label_names: Mapping[int, str] | None) -> tuple[list[str], list[str | None]]:
    """Ids and labels of the table (first group) and the objects: from the label source, else table, segment_N."""
    if labels is None:
        return [TABLE] + [f"segment_{i}" for i in range(1, len(groups))], [None] * len(groups)
    ids, names = [], []
    for index, mask in enumerate(groups):
        known = labels[mask]
        known = known[known >= 0]
        if len(known) == 0:
            ids.append(TABLE if index == 0 else f"segment_{index}")
            names.append(None)
            continue
        values, counts = np.unique(known, return_counts=True)
        value = int(values[np.argmax(counts)])
        named = bool(label_names) and value in label_names
        label = _label_name(value, label_names[value]) if named else f"label_{value}"
        names.append(label)
        ids.append(_identifier(label))
    seen: dict[str, int] = {}
    for index, identifier in enumerate(ids):  # two segments with one majority label: cup, cup_2, ...
        seen[identifier] = seen.get(identifier, 0) + 1
        if seen[identifier] > 1:
            ids[index] = f"{identifier}_{seen[identifier]}"
    return ids, names


def _label_name(label: int, name: object) -> str:
    """``name``, the name of ``label`` that names a segment, or CloudError unless it is a non-empty string that does
    not make the object the id the reasoner keeps for the robot's hand (names of unused labels are never checked)."""
    from reasoner.scene import HAND_ID  # imported here: the reasoner's scene module needs rdflib

    if not isinstance(name, str) or not name:
        raise CloudError(f"label names: the name of label {label} must be a non-empty string, got {name!r}")
    if _identifier(name) == HAND_ID:
        raise CloudError(f"label names: label {label} is named {name!r}, but object id {HAND_ID!r} is kept for the "
                         "robot's hand; rename it")
    return name


def _identifier(label: str) -> str:
    """``label`` made into an object id matching [A-Za-z_][A-Za-z0-9_.-]*."""
    identifier = re.sub(r"[^A-Za-z0-9_.-]", "_", label)
    if not _ID.fullmatch(identifier):
        identifier = "_" + identifier
    return identifier


# ---------------------------------------------------------------------------------------------------- inputs

#: Suffixes of the images open3d reads (PNG, JPEG): depth images, colour images, label images.
DEPTH_SUFFIXES = (".png", ".jpg", ".jpeg")


def read_observation(path: str | Path, camera_pose=None, intrinsics: str | Path | None = None,
                     color: str | Path | None = None, depth_scale: float = 1000.0,
                     depth_trunc: float = 1000.0) -> Observation:
    """Read a PLY or PCD cloud, a labelled .npz, or a depth image (16-bit PNG with open3d's intrinsic JSON,
    PrimeSense defaults without one; ``depth_scale`` units per metre, zero pixels are missing) as a camera-frame
    Observation."""
    path = check_file(path)
    pose = _pose(camera_pose)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        observation = _read_npz_observation(path)
    elif suffix in CLOUD_SUFFIXES:
        cloud = read_cloud_file(path)
        observation = Observation(points=np.asarray(cloud.points, dtype=float),
                                  colors=np.asarray(cloud.colors) * 255.0 if cloud.has_colors() else None)
    elif suffix in DEPTH_SUFFIXES:
        return _read_depth_observation(path, intrinsics, color, depth_scale, depth_trunc)  # camera frame by nature
    else:
        raise CloudError(f"{path}: unknown input format {suffix!r} (expected .ply, .pcd, .npz or a depth image: "
                         f"{', '.join(DEPTH_SUFFIXES)})")
    if pose is None:
        return observation
    inverse = np.linalg.inv(pose)
    return Observation(points=observation.points @ inverse[:3, :3].T + inverse[:3, 3], colors=observation.colors)


def _read_npz_observation(path: Path) -> Observation:
    """The points (N x 3) and optional colours (N x 3, 0-255) of the .npz file at ``path``."""
    arrays = load_npz(path, ("points",), ("colors",))
    points = point_array(arrays["points"], f"{path}: points")
    colors = arrays.get("colors")
    if colors is not None:
        colors = real_array(colors, f"{path}: colors")
        if colors.shape != points.shape:
            raise CloudError(f"{path}: colors must be N x 3 like the points {points.shape}, got shape {colors.shape}")
        if not ((colors >= 0) & (colors <= 255)).all():
            raise CloudError(f"{path}: colors must lie in 0-255 (red, green, blue)")
    return Observation(points=points, colors=colors)


def _read_depth_observation(path: Path, intrinsics: str | Path | None, color: str | Path | None,
                            depth_scale: float, depth_trunc: float) -> Observation:
    """The depth image at ``path`` (and the colour image ``color``) as camera-frame points, one per pixel, NaN where
    the depth is zero."""
    import open3d as o3d

    if not (np.isfinite(depth_scale) and depth_scale > 0):
        raise CloudError(f"depth scale: expected a positive number of depth units per metre, got {depth_scale}")
    depth = _read_image(path)
    if depth.dtype != np.uint16:
        raise CloudError(f"{path}: a depth image must be 16-bit (got {8 * depth.dtype.itemsize}-bit)")
    if depth.ndim != 2:
        raise CloudError(f"{path}: a depth image must have one channel, got shape {depth.shape}")
    if not (depth > 0).any():
        raise CloudError(f"{path}: the depth image has no valid (non-zero) pixel")
    camera = _camera(intrinsics)
    if (camera.height, camera.width) != depth.shape:
        raise CloudError(f"{path}: the depth image is {depth.shape[1]} x {depth.shape[0]}, the intrinsics "
                         f"{camera.width} x {camera.height}")
    cloud = o3d.geometry.PointCloud.create_from_depth_image(
        o3d.geometry.Image(depth), camera, depth_scale=depth_scale, depth_trunc=depth_trunc,
        project_valid_depth_only=False)
    points = np.asarray(cloud.points, dtype=float)
    points[(depth.reshape(-1) <= 0)] = np.nan
    colors = None if color is None else _color_image(color, depth.shape)
    return Observation(points=points, colors=colors, shape=depth.shape)


def _read_image(path: str | Path) -> np.ndarray:
    """The pixels of the PNG or JPEG image at ``path`` (open3d's reader), or raise CloudError if there are none."""
    import open3d as o3d

    path = check_file(path)
    with quiet_open3d():
        image = o3d.io.read_image(str(path))
    if image.is_empty():
        raise CloudError(f"{path}: not a readable image (open3d reads PNG and JPEG files)")
    return np.asarray(image)


def _color_image(path: str | Path, shape: tuple[int, int]) -> np.ndarray:
    """The colours (H * W, 3) of the colour image at ``path``, which must be as large as the depth image (H, W)."""
    image = _read_image(path)
    if image.ndim != 3 or image.shape[:2] != shape:
        raise CloudError(f"{path}: the colour image must be H x W x 3 like the depth image {shape}, got shape "
                         f"{image.shape}")
    return image[..., :3].reshape(-1, 3).astype(float)


def _camera(intrinsics: str | Path | None):
    """open3d's pinhole camera read from the intrinsic JSON ``intrinsics``, or PrimeSense's defaults without one."""
    import open3d as o3d

    if intrinsics is None:
        return o3d.camera.PinholeCameraIntrinsic(o3d.camera.PinholeCameraIntrinsicParameters.PrimeSenseDefault)
    return _read_intrinsics(check_file(intrinsics))


def _read_intrinsics(path: Path):
    """open3d's pinhole intrinsic JSON at ``path`` (``width``, ``height``, ``intrinsic_matrix``: 9 numbers, column by
    column) as open3d's camera, checked. Read here rather than by open3d, whose reader takes a file with a field
    missing or malformed as fx = fy = 1, cx = cy = 0 and says nothing."""
    import open3d as o3d

    fields = read_json(path, "an open3d intrinsic JSON file")
    if not isinstance(fields, dict):
        raise CloudError(f"{path}: not an open3d intrinsic JSON file (no object of width, height, intrinsic_matrix)")
    width, height, matrix = fields.get("width"), fields.get("height"), fields.get("intrinsic_matrix")
    if not all(type(size) is int and size > 0 for size in (width, height)):
        raise CloudError(f"{path}: width and height must be positive whole numbers of pixels, got {width!r} and "
                         f"{height!r}")
    if not (isinstance(matrix, list) and len(matrix) == 9 and all(type(v) in (int, float) for v in matrix)):
        raise CloudError(f"{path}: intrinsic_matrix must be a list of 9 numbers (the 3 x 3 matrix column by column)")
    fx, fy, cx, cy = matrix[0], matrix[4], matrix[6], matrix[7]
    if not (np.isfinite(matrix).all() and fx > 0 and fy > 0):
        raise CloudError(f"{path}: the focal lengths must be positive finite numbers of pixels, got fx {fx}, fy {fy}")
    if matrix[2::3] != [0, 0, 1]:
        raise CloudError(f"{path}: the matrix's last row must be 0 0 1, got {matrix[2::3]} (intrinsic_matrix lists "
                         "the matrix column by column)")
    if not (0 <= cx < width and 0 <= cy < height):
        raise CloudError(f"{path}: the principal point ({cx}, {cy}) lies outside the {width} x {height} image")
    return o3d.camera.PinholeCameraIntrinsic(width, height, fx, fy, cx, cy)


def read_label_source(path: str | Path, count: int, names_path: str | Path | None = None
                      ) -> tuple[np.ndarray, dict[int, str] | None]:
    """Read a label source for ``count`` points: a labelled .npz (labels and names), an .npy or a label image (one
    integer per point or pixel), and optionally a JSON mapping {"label": "name"}."""
    path = check_file(path)
    names: dict[int, str] | None = None
    suffix = path.suffix.lower()
    if suffix == ".npz":
        arrays = load_npz(path, ("labels",), ("names",))
        labels = arrays["labels"]
        if "names" in arrays:
            names = dict(enumerate(name_list(arrays["names"], str(path))))
    elif suffix == ".npy":
        labels = load_npy(path)
    elif suffix in DEPTH_SUFFIXES:
        labels = _read_image(path)
    else:
        raise CloudError(f"{path}: unknown label format {suffix!r} (expected .npz, .npy or an image)")
    if labels.size != count or not np.issubdtype(labels.dtype, np.integer):
        raise CloudError(f"{path}: expected {count} integer labels, got {labels.size} of {labels.dtype}")
    if labels.max() > np.iinfo(np.int64).max:
        raise CloudError(f"{path}: label {labels.max()} is too large (labels must fit a 64-bit integer)")
    if names_path is not None:
        names = _read_label_names(check_file(names_path))
    return labels.reshape(-1).astype(np.int64), names


def _read_label_names(path: Path) -> dict[int, object]:
    """The JSON mapping {"label": "name"} at ``path`` as {label: name}; ``perceive`` checks the names it uses."""
    what = "a JSON mapping from label to name"
    mapping = read_json(path, what)
    if not isinstance(mapping, dict):
        raise CloudError(f"{path}: not {what} (a JSON {type(mapping).__name__}, not an object)")
    try:
        return {int(key): value for key, value in mapping.items()}
    except ValueError as error:
        raise CloudError(f"{path}: not {what} ({error})") from None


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

