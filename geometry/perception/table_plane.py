"""The dominant (table) plane of a cloud, by open3d's RANSAC (``PointCloud.segment_plane``) on a seeded sample of
the points, refined by least squares on its inliers among all of them.

A plane is ``normal . p + offset = 0`` with ``normal`` a unit vector and lengths in metres, in the frame of the
points given; the normal is turned towards the camera (the side the camera sees, which for a table is up)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reasoner.errors import CloudError


#: RANSAC inlier distance (m): a few times a Kinect-like sensor's noise at 1 m, and above the voxel size.
DEFAULT_DISTANCE = 0.01


#: RANSAC iterations: a plane covering a tenth of the points is found with probability 1 - 1e-4 after ~9200,
#: a third of them after ~250; open3d stops early once its probability target is met.
DEFAULT_ITERATIONS = 1000

#: Points RANSAC looks at (a seeded sample of them when there are more): each iteration scores every point it is
#: given, and a table seen among 40 boxes covers half of them, so open3d needs some 300 iterations there; 4,000
#: points find the same plane (to 0.5 mm over the table, measured) in a sixth of the time, and the least-squares
#: refit on the inliers among all the points does not depend on which were sampled.
DEFAULT_SAMPLE = 4000


@dataclass(frozen=True)
class Plane:
    """A plane ``normal . p + offset = 0`` (unit ``normal``, ``offset`` metres) in the frame of its points."""

    normal: tuple[float, float, float]
    offset: float

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """(N,) signed distance (m) of ``points`` (N, 3) to the plane, positive on the normal's side."""
        return np.asarray(points, dtype=float) @ np.asarray(self.normal) + self.offset

    def transformed(self, transform: np.ndarray) -> "Plane":
        """The same plane in another frame, given the 4 x 4 rigid ``transform`` from this frame to that one."""
        normal = transform[:3, :3] @ np.asarray(self.normal)
        point = transform[:3, :3] @ (-self.offset * np.asarray(self.normal)) + transform[:3, 3]
        return Plane(tuple(float(v) for v in normal), float(-normal @ point))


def ransac_plane(points: np.ndarray, distance_threshold: float = DEFAULT_DISTANCE,
                 num_iterations: int = DEFAULT_ITERATIONS, viewpoint: np.ndarray | None = None,
                 seed: int = 0, sample: int = DEFAULT_SAMPLE) -> tuple[Plane, np.ndarray]:
    """Fit the dominant plane to ``points`` (N, 3, metres) by RANSAC on at most ``sample`` of them (seeded), then by
    least squares to the points within ``distance_threshold`` of it; return it (normal towards ``viewpoint``,
    default the origin, i.e. the camera in the camera frame) and the (N,) boolean inlier mask."""
    import open3d as o3d

    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 3:
        raise CloudError("plane: at least three points are needed to fit a plane")
    if not np.isfinite(points).all():
        raise CloudError("plane: the points have NaN or infinite coordinates")
    sampled = points
    if len(points) > sample:
        sampled = points[np.sort(np.random.default_rng(seed).choice(len(points), sample, replace=False))]
    o3d.utility.random.seed(seed)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(sampled))
    (a, b, c, d), _ = cloud.segment_plane(distance_threshold, 3, num_iterations)
    length = float(np.linalg.norm([a, b, c]))
    if not length > 0:
        raise CloudError("plane: RANSAC found no plane (degenerate points)")
    normal, offset = _refit(points, np.array([a, b, c]) / length, d / length, distance_threshold)
    view = np.zeros(3) if viewpoint is None else np.asarray(viewpoint, dtype=float)
    if normal @ view + offset < 0:
        normal, offset = -normal, -offset
    plane = Plane(tuple(float(v) for v in normal), float(offset))
    return plane, np.abs(plane.signed_distance(points)) <= distance_threshold


def _refit(points: np.ndarray, normal: np.ndarray, offset: float, distance: float) -> tuple[np.ndarray, float]:
    """The least-squares plane (the centroid and the direction of least variance) of the ``points`` within
    ``distance`` of the plane ``normal . p + offset = 0``, its normal on the same side; that plane where fewer than
    three points are so near."""
    near = points[np.abs(points @ normal + offset) <= distance]
    if len(near) < 3:
        return normal, offset
    centre = near.mean(axis=0)
    _, _, axes = np.linalg.svd(near - centre, full_matrices=False)
    fitted = axes[2] if axes[2] @ normal >= 0 else -axes[2]
    return fitted, float(-fitted @ centre)
