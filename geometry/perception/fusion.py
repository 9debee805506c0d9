"""Several views of one table fused into one scene graph, which recovers what one view cannot see: a contact on an
object's far side, an object hidden behind another, the lowest points of an object seen from above.

Each view is segmented on its own, in its camera frame, exactly as one view is (``geometry.perception.pipeline``:
the convexity test needs the normals turned towards one camera). Its objects are then matched to the other views'
objects in the world frame: an object of one view is an object of another when, of its points that lie within
``match_distance`` of some object of that other view (what both views see of it), at least ``match_share`` lie
within it of that object's points, and they are at least ``seen_share`` of its points (the same surface seen twice;
two touching objects come that close only along their contact). Matched objects are joined (connected
components); where one view holds two objects of such a group and another view one (one view merged what the other
tells apart, the commonest failure of one view), the count of objects most views give decides, of ties the largest,
and the other views' points go to the nearest of that view's objects. On a tie (with two views, whenever they
disagree) that view's pieces that meet without a concave crease are joined: two objects meet at a concave crease
(a box beside a taller one, a ball on a box), while one view's split of one object runs along its smooth side or
a convex edge. Touching and support are computed once, on
the joined clouds, over the first view's table plane (the reference view's; it also orders the ids ``segment_1``,
``segment_2`` ... left to right in its image).

World frame, metres; its z axis is up (the simulation's and ROS's convention) unless ``gravity`` is given. The
views must see the table: a view whose table plane is tilted more than ``level_angle`` from level sees no table
(a wall, an object's side); a view whose camera lies below the table plane sees it from the back (its underside);
a view whose table plane lies more than ``plane_gap`` from the first view's has a camera pose that does not agree
with the others. Depth images must be of one size (one camera that turns its head). Each is a CloudError naming
the view.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from geometry.arrays import kd_tree, unit_vector
from geometry.io.frames import check_pose, read_label_source, read_observation
from geometry.perception.pipeline import Perception, PerceptionParams, object_groups, perceive, scene_of_groups
from geometry.perception.table_plane import Plane
from reasoner.errors import CloudError
from reasoner.scene import Scene


@dataclass(frozen=True, eq=False)
class View:
    """One frame of several: ``points`` (N, 3) in its camera frame, metres (NaN rows where nothing is measured),
    ``pose`` its camera-to-world 4 x 4 (None: none, which fusion refuses and a stream allows), ``colors`` (N, 3)
    0-255 or None, ``labels`` (N,) integers or None (a label source, as for one view) with ``label_names``,
    ``shape`` (H, W) of a depth image or None, and the ``name`` that messages give it."""

    points: np.ndarray
    pose: np.ndarray | None
    colors: np.ndarray | None = None
    labels: np.ndarray | None = None
    label_names: Mapping[int, str] | None = None
    shape: tuple[int, int] | None = None
    name: str = "view"


@dataclass(frozen=True)
class FusionParams:
    """How views are matched and checked (see the module docstring): ``match_distance`` m (None: the voxel
    resolution), ``match_share`` and ``seen_share`` of an object's points, ``level_angle`` degrees, ``plane_gap``
    m, and the crease test of pieces on a tie (``_one_object``): ``crease_angle`` degrees, ``crease_radius`` m,
    ``crease_samples`` and ``concave_share``."""

    match_distance: float | None = None
    match_share: float = 0.5
    seen_share: float = 0.1
    level_angle: float = 20.0
    plane_gap: float = 0.02
    crease_angle: float = 20.0
    crease_radius: float = 0.012
    crease_samples: int = 40
    concave_share: float = 0.2


@dataclass(frozen=True, eq=False)
class Fusion:
    """The fused result: the ``scene`` (the reasoner's Scene), ``clouds`` {id: (n, 3) world points} joined over the
    views, ``ids`` (table first), ``point_labels`` per view ((N_i,) index into ``ids``, -1 in no object), the table
    ``plane`` and ``up`` (world frame), each view's own Perception in ``views`` and the seconds of each stage."""

    scene: Scene
    clouds: dict[str, np.ndarray]
    ids: tuple[str, ...]
    point_labels: tuple[np.ndarray, ...]
    plane: Plane
    up: np.ndarray
    views: tuple[Perception, ...]
    timings: dict[str, float]

    def in_view(self, index: int) -> Perception:
        """The fused objects and scene graph as view ``index`` sees them (its points labelled with the fused ids),
        for pictures and for scoring a view."""
        return Perception(scene=self.scene, clouds=self.clouds, ids=self.ids, point_labels=self.point_labels[index],
                          plane=self.plane, up=self.up, timings=self.timings)


def perceive_views(views: Sequence[View], gravity=None, name: str = "scene",
                   params: PerceptionParams = PerceptionParams(), fusion: FusionParams = FusionParams()) -> Fusion:
    """Perceive each of ``views`` and fuse them into one scene graph in the world frame (module docstring);
    ``gravity`` (3,, world frame, any length) defaults to minus z for the checks and to minus the table normal for
    touching and support, as for one view."""
    if len(views) == 0:
        raise CloudError("perceive: no view given")
    world_up = np.array([0.0, 0.0, 1.0]) if gravity is None else -unit_vector(gravity, "gravity")
    _check_views(views)
    results = []
    for view in views:
        results.append(_perceive_view(view, params))
        _check_level(view, results[-1].plane, world_up, fusion)
    plane = _reference_plane(views, results, fusion)
    start = time.perf_counter()
    cameras = [check_pose(view.pose)[:3, 3] for view in views]
    segment = np.concatenate(_fused_segments(results, cameras, params, fusion))
    world = np.concatenate([_moved(view.points, check_pose(view.pose)) for view in views])
    reference = np.linalg.inv(check_pose(views[0].pose))
    point_group = object_groups(_moved(world, reference), segment, params.min_object_points)
    labels = None
    if all(view.labels is not None for view in views):
        labels = np.concatenate([np.asarray(view.labels).reshape(-1) for view in views])
    names: dict[int, str] = {}
    for view in reversed(views):  # the first view's name of a label wins
        names.update(view.label_names or {})
    timings = {f"view {i + 1}": sum(result.timings.values()) for i, result in enumerate(results)}
    up = np.asarray(plane.normal) if gravity is None else world_up
    fused = scene_of_groups(world, point_group, labels, names or None, plane, up, name, params, timings, start)
    ends = np.cumsum([len(view.points) for view in views])[:-1]
    return Fusion(scene=fused.scene, clouds=fused.clouds, ids=fused.ids,
                  point_labels=tuple(np.split(fused.point_labels, ends)), plane=plane, up=up, views=tuple(results),
                  timings=fused.timings)


def _check_views(views: Sequence[View]) -> None:
    """CloudError unless every view has its camera pose and the views' depth images (those with a ``shape``) are of
    one size."""
    for view in views:
        if view.pose is None:
            raise CloudError(f"{view.name}: a view to fuse needs its camera pose (camera-to-world)")
    images = [view for view in views if view.shape is not None]
    for view in images[1:]:
        if tuple(view.shape) != tuple(images[0].shape):
            (h, w), (h0, w0) = view.shape, images[0].shape
            raise CloudError(f"{view.name}: the frame is {w} x {h} pixels, {images[0].name} {w0} x {h0}: the views "
                             "must be frames of one camera, of one size")


def _perceive_view(view: View, params: PerceptionParams) -> Perception:
    """``view`` perceived on its own (world frame out), its errors naming it."""
    try:
        return perceive(view.points, view.colors, view.pose, view.labels, view.label_names, name=view.name,
                        params=params)
    except CloudError as error:
        raise CloudError(f"{view.name}: {error}") from None


def _check_level(view: View, plane: Plane, up: np.ndarray, fusion: FusionParams) -> None:
    """CloudError unless ``view``'s table ``plane`` (world frame, its normal turned towards the view's camera) is
    level to ``level_angle`` and seen from above: a camera below it sees the table from the back, its underside."""
    level = np.cos(np.radians(fusion.level_angle))
    slope = float(np.asarray(plane.normal) @ up)
    if slope <= -level:
        raise CloudError(f"{view.name}: the camera is below the table plane: a frame from the back of the table "
                         "(its underside)")
    if slope < level:
        tilt = np.degrees(np.arccos(np.clip(abs(slope), -1.0, 1.0)))
        raise CloudError(f"{view.name}: no table in view: the dominant plane is tilted {tilt:.0f} degrees from "
                         f"level (at most {fusion.level_angle:g})")


def _reference_plane(views: Sequence[View], results: Sequence[Perception], fusion: FusionParams) -> Plane:
    """The first view's table plane (its normal up: the views are seen from above), once every other view's table
    is checked to lie on it to ``plane_gap`` (CloudError naming the view otherwise: the poses do not agree)."""
    plane = results[0].plane
    for view, result in zip(views[1:], results[1:]):
        gap = float(np.median(np.abs(plane.signed_distance(result.clouds[result.ids[0]]))))
        if gap > fusion.plane_gap:
            raise CloudError(f"{view.name}: its table lies {gap * 100:.1f} cm from the table of {views[0].name} "
                             f"(at most {fusion.plane_gap * 100:g} cm): the camera poses do not agree")
    return plane


def _moved(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """``points`` (N, 3) moved by the 4 x 4 rigid ``pose``."""
    return np.asarray(points, dtype=float) @ pose[:3, :3].T + pose[:3, 3]


def _fused_segments(results: Sequence[Perception], cameras: Sequence[np.ndarray], params: PerceptionParams,
                    fusion: FusionParams) -> list[np.ndarray]:
    """Per view, the fused object of each of its points (0 the table, 1, 2 ... the fused objects, -1 none);
    ``cameras`` the views' camera centres (world frame)."""
    distance = params.supervoxels.voxel_resolution if fusion.match_distance is None else fusion.match_distance
    parts = [(v, k) for v, result in enumerate(results) for k in range(1, len(result.ids))]
    clouds = [results[v].clouds[results[v].ids[k]] for v, k in parts]
    trees = [kd_tree(cloud) for cloud in clouds]
    rows, cols = [], []
    for view in range(len(results)):
        mine = [m for m, (v, _) in enumerate(parts) if v == view]
        if not mine:
            continue
        seen = kd_tree(np.concatenate([clouds[m] for m in mine]))  # every object this view sees
        for a, (view_a, _) in enumerate(parts):
            if view_a == view:
                continue
            matched = _matches(clouds[a], [trees[b] for b in mine], seen, distance, fusion)
            rows += [a] * len(matched)
            cols += [mine[i] for i in matched]
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(parts), len(parts)))
    _, group_of_part = connected_components(graph, directed=False)
    segments = [np.where(result.point_labels == 0, 0, -1) for result in results]
    fused = 0
    for group in np.unique(group_of_part):
        members = np.flatnonzero(group_of_part == group)
        views_of = [parts[m][0] for m in members]
        seeds = [m for m in members if parts[m][0] == _deciding_view(views_of)]
        joined = np.arange(len(seeds))
        if _tied(views_of):
            joined = _joined_pieces([clouds[m] for m in seeds], cameras[parts[seeds[0]][0]], fusion)
        seed_tree = kd_tree(np.concatenate([clouds[m] for m in seeds]))
        seed_of_point = np.concatenate([np.full(len(clouds[m]), joined[i]) for i, m in enumerate(seeds)])
        for m in members:
            v, k = parts[m]
            if m in seeds:
                nearest = np.full(len(clouds[m]), joined[seeds.index(m)])
            else:
                nearest = seed_of_point[seed_tree.query(clouds[m], k=1)[1]]
            segments[v][results[v].point_labels == k] = fused + 1 + nearest
        fused += int(joined.max()) + 1
    return segments


def _deciding_view(views_of: list[int]) -> int:
    """The view that gives the objects of a group of matched objects (``views_of``: the view of each): of the counts
    of objects the views give, the commonest, and of ties the largest (a view merging two objects is commoner than
    one splitting an object), then the first view."""
    counts = {view: views_of.count(view) for view in set(views_of)}
    votes = list(counts.values())
    return max(counts, key=lambda view: (votes.count(counts[view]), counts[view], -view))


def _tied(views_of: list[int]) -> bool:
    """Whether the views of a group of matched objects (``views_of``: the view of each) give two counts of objects
    equally often (with two views: whenever they disagree)."""
    counts = [views_of.count(view) for view in set(views_of)]
    votes = [counts.count(count) for count in set(counts)]
    return votes.count(max(votes)) > 1


def _joined_pieces(pieces: Sequence[np.ndarray], camera: np.ndarray, fusion: FusionParams) -> np.ndarray:
    """The fused object (0, 1 ...) of each of one view's ``pieces`` (world points; ``camera`` the view's camera
    centre) when the views tie on their count: pieces that meet without a concave crease (``_one_object``) are one
    object split, pieces that meet at a concave crease (two objects) or do not meet stay apart."""
    pairs = [(a, b) for a in range(len(pieces)) for b in range(a + 1, len(pieces))
             if _one_object(pieces[a], pieces[b], camera, fusion)]
    rows, cols = zip(*pairs) if pairs else ((), ())
    graph = coo_matrix((np.ones(len(pairs)), (rows, cols)), shape=(len(pieces), len(pieces)))
    return connected_components(graph, directed=False)[1]


def _one_object(a: np.ndarray, b: np.ndarray, camera: np.ndarray, fusion: FusionParams) -> bool:
    """Whether the pieces ``a`` and ``b`` (n, 3 world points of the view whose camera centre is ``camera``) are one
    object split: they meet, and fewer than ``concave_share`` of the points sampled along where they meet, from
    either side (``_creases``), lie on a concave crease."""
    trees = kd_tree(a), kd_tree(b)
    creases = _creases(a, b, *trees, camera, fusion) + _creases(b, a, *reversed(trees), camera, fusion)
    return bool(creases) and float(np.mean(creases)) < fusion.concave_share


def _creases(a: np.ndarray, b: np.ndarray, tree_a, tree_b, camera: np.ndarray, fusion: FusionParams) -> list[bool]:
    """At up to ``crease_samples`` points of ``a`` within ``crease_radius`` of ``b`` (evenly spaced in ``a``'s
    order; ``tree_a``, ``tree_b`` their k-d trees), whether they lie on a concave crease: the patches of ``a`` and
    of ``b`` within ``crease_radius`` of the point and of its nearest point of ``b`` have least-squares normals n
    (turned towards ``camera``) more than ``crease_angle`` apart and concave by LCCP's test, (n_a - n_b) . (c_a -
    c_b) < 0 for their centroids c."""
    gap, nearest = tree_b.query(a, k=1)
    band = np.flatnonzero(gap < fusion.crease_radius)
    creases = []
    for index in band[::max(1, len(band) // fusion.crease_samples)]:
        patch_a = a[tree_a.query_ball_point(a[index], fusion.crease_radius)]
        patch_b = b[tree_b.query_ball_point(b[nearest[index]], fusion.crease_radius)]
        if len(patch_a) < 5 or len(patch_b) < 5:
            continue
        (centre_a, normal_a), (centre_b, normal_b) = (_patch(patch, camera) for patch in (patch_a, patch_b))
        bent = float(normal_a @ normal_b) < np.cos(np.radians(fusion.crease_angle))
        creases.append(bent and float((normal_a - normal_b) @ (centre_a - centre_b)) < 0)
    return creases


def _patch(points: np.ndarray, camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The centroid of ``points`` (n, 3) and the unit normal of their least-squares plane, turned towards
    ``camera``."""
    centre = points.mean(axis=0)
    normal = np.linalg.eigh((points - centre).T @ (points - centre))[1][:, 0]
    return centre, (normal if float(normal @ (camera - centre)) >= 0 else -normal)


def _matches(points: np.ndarray, others: Sequence, seen, distance: float, fusion: FusionParams) -> list[int]:
    """Which of another view's objects (their k-d trees ``others``) the object ``points`` of one view is: of its
    points within ``distance`` of some object of that view (``seen``: the tree of all their points), at least
    ``match_share`` lie within it of the other object's; none unless they are ``seen_share`` of ``points``."""
    seen_points = points[np.isfinite(seen.query(points, k=1, distance_upper_bound=distance)[0])]
    if len(seen_points) == 0 or len(seen_points) < fusion.seen_share * len(points):
        return []
    return [index for index, other in enumerate(others)
            if np.isfinite(other.query(seen_points, k=1, distance_upper_bound=distance)[0]).mean()
            >= fusion.match_share]


def perceive_files(paths: Sequence[str | Path], poses: Sequence, labels: Sequence[str | Path | None] | None = None,
                   label_names: Sequence[str | Path | None] | None = None,
                   intrinsics: Sequence[str | Path | None] | None = None,
                   colors: Sequence[str | Path | None] | None = None, depth_scale: float = 1000.0,
                   params: PerceptionParams = PerceptionParams(), name: str = "scene") -> Fusion:
    """Read the frames at ``paths`` (see ``read_observation``), each with its camera pose (4 x 4, camera-to-world)
    and optional label source, intrinsics and colour image (one per frame, or None), then ``perceive_views`` them."""
    count = len(paths)
    labels, label_names, intrinsics, colors = ([None] * count if given is None else given
                                               for given in (labels, label_names, intrinsics, colors))
    views = []
    for index, path in enumerate(paths):
        what = f"frame {index + 1} ({path})"
        try:
            observation = read_observation(path, poses[index], intrinsics[index], colors[index], depth_scale)
            label_array = names = None
            if labels[index] is not None:
                label_array, names = read_label_source(labels[index], len(observation.points), label_names[index])
        except CloudError as error:
            raise CloudError(f"{what}: {error}") from None
        views.append(View(observation.points, poses[index], observation.colors, label_array, names,
                          observation.shape, what))
    return perceive_views(views, name=name, params=params)
