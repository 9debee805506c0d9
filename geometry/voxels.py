"""Voxelising an object's cloud and estimating surface normals on it, all in the cloud's frame (metres).

Voxelising keeps one point per occupied voxel (the mean of the cloud's points in it, as open3d's ``voxel_down_sample``
gives it), in the lexicographic order of the cells. Normals are unit vectors from a principal-component fit to a
voxel's nearest voxels, oriented away from the object's centroid; they are computed only where asked, because the
direction method needs them on the near sides alone (:func:`local_planes` fits every voxel of such a side,
:meth:`Voxels.normals` a few voxels of a whole object). A large object can be voxelised only in a box
(:func:`voxelise_near`), giving the voxels the whole cloud's grid gives there.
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
        return self.outward(normals, index)

    def outward(self, normals: np.ndarray, index: np.ndarray) -> np.ndarray:
        """``normals`` (len(index), 3) at the voxels ``index``, flipped in place where they point towards the
        centroid; returned."""
        inward = np.einsum("ij,ij->i", normals, self.points[index] - self.centroid) < 0
        normals[inward] *= -1
        return normals


def bounds(points: np.ndarray, what: str = "cloud") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Check one object's ``points`` (N, 3, metres) and return them as float64 with their axis-aligned bounding box
    corners ``low`` and ``high`` (3,, metres); raise CloudError if they are empty, not finite or all identical."""
    points = check_points(points, what)
    low, high = _corners(points)
    if (high - low).max() == 0:
        raise CloudError(f"{what}: the cloud is a single point" if len(points) == 1
                         else f"{what}: all {len(points)} points are identical")
    return points, low, high


def voxelise(points: np.ndarray, voxel: float = DEFAULT_VOXEL, what: str = "cloud") -> Voxels:
    """Voxelise one object's ``points`` (N, 3, metres) with cubic voxels of edge ``voxel`` metres."""
    check_voxel(voxel)
    points, low, high = bounds(points, what)
    check_grid(low, high, voxel, what)
    return checked_voxelise(points, low, voxel)


def check_voxel(voxel: float) -> None:
    """Raise CloudError unless ``voxel`` is a positive, finite number of metres."""
    if not (np.isfinite(voxel) and voxel > 0):
        raise CloudError(f"the voxel size must be a positive number of metres, got {voxel}")


def check_grid(low: np.ndarray, high: np.ndarray, voxel: float, what: str = "cloud") -> None:
    """Raise CloudError if a cloud with corners ``low`` and ``high`` (metres) spans more voxels of ``voxel`` metres
    along an axis than a 64-bit cell number holds comfortably (2 ** 62 voxels: about 2.3e16 m in 5 mm voxels)."""
    if not ((high - low) / voxel).max() < 2**62:
        raise CloudError(f"{what}: the cloud is {(high - low).max():.3g} m wide, too wide for voxels of {voxel:g} m")


def checked_voxelise(points: np.ndarray, low: np.ndarray, voxel: float) -> Voxels:
    """:func:`voxelise` for ``points`` and their ``low`` corner that :func:`bounds` has already returned, and a valid
    ``voxel``; checking 20,000 points again costs about a tenth of voxelising them."""
    return _voxels(points, points, _cells(points, low, voxel))


def voxelise_near(points: np.ndarray, low: np.ndarray, voxel: float, box_low: np.ndarray,
                  box_high: np.ndarray) -> Voxels | None:
    """The voxels of :func:`checked_voxelise` (``points`` checked, ``low`` their low corner, metres) whose cells meet
    the box from ``box_low`` to ``box_high`` (metres); ``None`` if there are none. The centroid is still that of all
    ``points``. They are a subsequence of all the cloud's voxels, each bit for bit the same: a large neighbour (a
    table) is needed only near the main object.
    """
    origin = low - voxel * 0.5
    first = np.maximum(np.floor((box_low - origin) / voxel), 0)  # no cell lies below 0
    last = np.floor((box_high - origin) / voxel)
    # Cells only for the points near the box (a voxel of margin keeps every point whose cell meets it), and then the
    # exact test on them: a table's crop reads its whole cloud once instead of three times.
    near = np.flatnonzero(in_box(points, origin + (first - 1) * voxel, origin + (last + 2) * voxel))
    cells = _cells(points[near], low, voxel)
    keep = in_box(cells, first, last)
    if not keep.any():
        return None
    near = near[keep]
    return _voxels(points, points[near], cells[keep] - first.astype(np.int64))  # first <= a cell: no overflow


def _cells(points: np.ndarray, low: np.ndarray, voxel: float) -> np.ndarray:
    """The grid cell (n, 3, whole numbers) of each of ``points`` on open3d's grid for a cloud whose low corner is
    ``low``: it starts half a voxel below it."""
    return ((points - (low - voxel * 0.5)) / voxel).astype(np.int64)  # truncating is flooring: every offset is > 0


def _voxels(points: np.ndarray, kept: np.ndarray, cells: np.ndarray) -> Voxels:
    """The voxels of ``kept`` (some of ``points``, whose centroid they get) in their ``cells`` (whole numbers >= 0).

    Each voxel is bit for bit the one open3d's ``voxel_down_sample`` gives (the sum of its points in their order
    divided by their count), and the voxels come in the lexicographic order of their cells (x, then y, then z), so
    that part of a cloud gives a subsequence of the whole. Written with numpy because open3d cannot voxelise part of
    a cloud on the whole cloud's grid, and summing on a dense grid with ``np.bincount`` takes half the time of
    ``voxel_down_sample``'s hash map.
    """
    centres = _cell_means(kept, cells)
    centroid = np.array([points[:, axis].mean() for axis in range(3)])
    low, high = _corners(centres)
    for array in (centres, centroid, low, high):
        array.setflags(write=False)
    return Voxels(centres, centroid, kd_tree(centres), low, high)


#: Grid cells per point up to which cell sums are taken on a dense grid; a sparser cloud sorts its cell numbers. The
#: two take the same time at about 6 to 7 cells per point (20,000 points: boxes, tables and random volumes measured).
DENSE_CELLS = 6


def _cell_means(points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """The mean (metres) of ``points`` (n, 3) in each distinct cell of ``cells`` (n, 3, whole numbers >= 0), summed
    in the points' order, in the lexicographic order of the cells."""
    extent = [int(cells[:, axis].max()) + 1 for axis in range(3)]
    size = extent[0] * extent[1] * extent[2]  # Python integers: no overflow
    coordinates = np.ascontiguousarray(points.T)
    if size <= DENSE_CELLS * len(points):  # a dense grid: no sort
        linear = cell_numbers(cells, extent)
        counts = np.bincount(linear, minlength=size)
        occupied = np.flatnonzero(counts)
        counts = counts[occupied]
        sums = [np.bincount(linear, coordinate, size)[occupied] for coordinate in coordinates]
    else:
        if size < 2**63:
            _, cell, counts = np.unique(cell_numbers(cells, extent), return_inverse=True, return_counts=True)
        else:  # a cloud kilometres wide in millimetre voxels: rows, not cell numbers
            _, cell, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
            cell = cell.ravel()  # numpy gives the inverse of rows a column's shape in some versions
        sums = [np.bincount(cell, coordinate, len(counts)) for coordinate in coordinates]
    return np.column_stack(sums) / counts[:, None]


def cell_numbers(cells: np.ndarray, extent: list[int]) -> np.ndarray:
    """Each of ``cells`` (n, 3, whole numbers >= 0, below ``extent`` per axis) numbered in lexicographic order."""
    return (cells[:, 0] * extent[1] + cells[:, 1]) * extent[2] + cells[:, 2]


def in_box(points: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Whether each of ``points`` (n, 3) lies in the box from ``low`` to ``high`` (3,), column by column: numpy's
    ``all(axis=1)`` over (n, 3) is about ten times slower."""
    inside = (points[:, 0] >= low[0]) & (points[:, 0] <= high[0])
    for axis in (1, 2):
        inside &= (points[:, axis] >= low[axis]) & (points[:, axis] <= high[axis])
    return inside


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


def local_planes(points: np.ndarray, neighbours: int) -> tuple[np.ndarray, np.ndarray]:
    """Unsigned unit normals (n, 3) and ascending covariance eigenvalues (n, 3, square metres) of the planes fitted to
    the ``neighbours`` of ``points`` (n, 3, metres) nearest each of them, itself included.

    The neighbour search, covariances and normals are open3d's (C++: ``estimate_covariances`` takes half the time of
    a scipy k-d tree query and numpy gathering on one core, and ``estimate_normals`` reuses its covariances). open3d
    runs on the threads its caller allows; the direction method allows one, since a few hundred fits gain little
    from a second thread on a shared machine.
    """
    import open3d as o3d

    count = min(neighbours, len(points))
    if count < 3:
        return np.tile([0.0, 0.0, 1.0], (len(points), 1)), np.zeros((len(points), 3))
    # Centred first: open3d sums squares in one pass, which loses every digit of a covariance far from the origin
    # (a scene a kilometre away gives random normals); differences, and so the fits, do not change. Column by
    # column, as in _corners.
    centre = np.array([points[:, axis].mean() for axis in range(3)])
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points - centre))
    search = o3d.geometry.KDTreeSearchParamKNN(count)
    cloud.estimate_covariances(search)
    cloud.estimate_normals(search)
    normals = np.array(cloud.normals)
    return normals, _eigenvalues(normals, np.asarray(cloud.covariances))


def _eigenvalues(normals: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """Ascending eigenvalues (m, 3) of ``covariances`` (m, 3, 3) whose smallest eigenvalue's unit eigenvectors are
    ``normals`` (m, 3): with the normal known, the other two are the roots of a quadratic, ten times faster than
    numpy's ``eigvalsh``, which loops over LAPACK one 3 x 3 matrix at a time."""
    smallest = np.einsum("ni,nij,nj->n", normals, covariances, normals)
    diagonal = covariances[:, [0, 1, 2], [0, 1, 2]]
    pairs = (diagonal[:, 0] * diagonal[:, 1] + diagonal[:, 0] * diagonal[:, 2] + diagonal[:, 1] * diagonal[:, 2]
             - covariances[:, 0, 1] ** 2 - covariances[:, 0, 2] ** 2 - covariances[:, 1, 2] ** 2)
    total = diagonal.sum(axis=1) - smallest  # the two larger eigenvalues: this sum and the product below
    spread = np.sqrt(np.maximum(total**2 - 4 * (pairs - smallest * total), 0.0))
    return np.column_stack([smallest, (total - spread) / 2, (total + spread) / 2])

