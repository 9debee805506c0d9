"""Voxelising an object's cloud and estimating surface normals on it, all in the cloud's frame (metres).

Voxelising keeps one point per occupied voxel (the mean of the cloud's points in it, open3d's ``voxel_down_sample``).
Normals are unit vectors from a principal-component fit to a voxel's nearest voxels, oriented away from the object's
centroid; they are computed only where asked, because the direction method needs them on the near sides alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from geometry.clouds import check_points
from reasoner.errors import CloudError

#: Voxel edge in metres, suited to a Kinect-like sensor at about 1 m.
DEFAULT_VOXEL = 0.005
#: Nearest voxels in a normal's plane fit: enough for a stable fit on noisy clouds, few enough to keep edges narrow.
NORMAL_NEIGHBOURS = 20


@dataclass(frozen=True, eq=False)
class Voxels:
    """One object's voxels: ``points`` (n, 3) voxel means in metres, the ``centroid`` (3,) of the original points, a
    k-d tree on ``points`` and the corners ``low`` and ``high`` (3,, metres) of their bounding box; all in the cloud's
    frame."""

    points: np.ndarray
    centroid: np.ndarray
    tree: cKDTree
    low: np.ndarray
    high: np.ndarray

    def __len__(self) -> int:
        return len(self.points)

    def normals(self, index: np.ndarray) -> np.ndarray:
        """Unit normals (len(index), 3) at the voxels ``index``, fitted to their nearest voxels, pointing away from
        the centroid."""
        normals, _ = plane_fit(self.points, self.points[index], self.tree, NORMAL_NEIGHBOURS)
        outward = np.einsum("ij,ij->i", normals, self.points[index] - self.centroid) < 0
        normals[outward] *= -1
        return normals


def bounds(points: np.ndarray, what: str = "cloud") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Check one object's ``points`` (N, 3, metres) and return them as float64 with their axis-aligned bounding box
    corners ``low`` and ``high`` (3,, metres); raise CloudError if they are empty, not finite or all identical."""
    points = check_points(points, what)
    low, high = _corners(points)
    if (high - low).max() == 0:
        raise CloudError(f"{what}: all {len(points)} points are identical")
    return points, low, high


def voxelise(points: np.ndarray, voxel: float = DEFAULT_VOXEL, what: str = "cloud") -> Voxels:
    """Voxelise one object's ``points`` (N, 3, metres) with cubic voxels of edge ``voxel`` metres."""
    import open3d as o3d  # imported here: reading a .npz must not need open3d

    points, _, _ = bounds(points, what)
    if not (np.isfinite(voxel) and voxel > 0):
        raise CloudError(f"{what}: the voxel size must be a positive number of metres, got {voxel}")
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points)).voxel_down_sample(voxel)
    centres = np.asarray(cloud.points).copy()
    centroid = points.mean(axis=0)
    low, high = _corners(centres)
    for array in (centres, centroid, low, high):
        array.setflags(write=False)
    return Voxels(centres, centroid, kd_tree(centres), low, high)


def kd_tree(points: np.ndarray) -> cKDTree:
    """A k-d tree on ``points`` (n, 3) with sliding-midpoint splits and uncompacted nodes: scipy's defaults (median
    splits, compacted nodes) take about twice as long to build and save nothing in the few hundred to few thousand
    queries made on each tree here. Queries give the same answers either way."""
    return cKDTree(points, balanced_tree=False, compact_nodes=False)


def _corners(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # Column by column: numpy's axis-0 reductions over a C-ordered (N, 3) array are about ten times slower.
    return (np.array([points[:, axis].min() for axis in range(3)]),
            np.array([points[:, axis].max() for axis in range(3)]))


def plane_fit(points: np.ndarray, queries: np.ndarray, tree: cKDTree, neighbours: int) -> tuple[np.ndarray, np.ndarray]:
    """Unsigned unit normals (m, 3) and ascending covariance eigenvalues (m, 3, square metres) of the planes fitted to
    the ``neighbours`` voxels of ``points`` nearest each of the ``queries``.

    Written with numpy rather than open3d's ``estimate_normals`` because open3d fits every point of a cloud, and only
    a few hundred voxels per object need a normal here.
    """
    count = min(neighbours, len(points))
    if count < 3 or len(queries) == 0:
        return np.tile([0.0, 0.0, 1.0], (len(queries), 1)), np.zeros((len(queries), 3))
    _, index = tree.query(queries, k=count)
    around = points[index.reshape(len(queries), count)]
    around = around - around.mean(axis=1, keepdims=True)
    values, vectors = np.linalg.eigh(np.matmul(around.transpose(0, 2, 1), around) / count)
    return np.ascontiguousarray(vectors[:, :, 0]), values
