"""The loops of VCCS supervoxels (geometry/perception/supervoxels.py) that numpy cannot vectorise or only by sorting,
compiled with numba: binning the points into voxels, each voxel's normal in closed form (PCL's eigen33), the seed
octree grown point by point, and the expansion, in which each supervoxel in turn takes voxels from the ones before
it, replayed in PCL's order exactly.

Written here because no maintained library implements VCCS for Python (PCL's Python bindings are unmaintained).
numba compiles each loop on its first call after an install or a change of this file (some 10 to 30 s, once;
``make setup`` does it) and caches the machine code; a new process then loads it (about half a second, once).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: How each loop is compiled: cached on disk (__pycache__, else numba's user-wide cache folder), and with numpy's
#: float division (0 / 0 is NaN, as in C++, where Python would raise).
compiled = njit(cache=True, error_model="numpy")
#: PCL's starting distance of every voxel (std::numeric_limits<float>::max()): a seed's own, until taken.
FLOAT_MAX = np.float32(np.finfo(np.float32).max)


@compiled
def expand(indptr, indices, xyz, normals, rgb, seeds, rounds, seed_resolution, color_importance,
           spatial_importance, normal_importance):
    """The owner (seed index, -1 if unreached) of each voxel after ``rounds`` rounds of PCL's expandSupervoxels.

    ``indptr``, ``indices``: the voxels' 26-neighbourhood (CSR, each voxel its own neighbour); ``xyz`` (V, 3,
    metres, camera frame), ``normals`` (V, 3, unit or NaN), ``rgb`` (V, 3, 0-255): the voxels' data, float32;
    ``seeds``: the seed voxel of each supervoxel, in PCL's order. In each round every live supervoxel in turn offers
    itself to the neighbours of the voxels it holds at its turn; a voxel goes to it if PCL's voxelDataDistance from
    its centroid is smaller than the voxel's (not recomputed when an owner moves: PCL's shortcut); voxels taken in
    a turn are expanded from in the next round. Then empty supervoxels die and the centroids are updated (mean
    position and colour, normalised sum of normals). The first round's centroids are zero, as PCL's are."""
    count, helpers = len(xyz), len(seeds)
    owner = np.full(count, -1, dtype=np.int32)
    distance = np.full(count, FLOAT_MAX, dtype=np.float32)
    for helper in range(helpers):
        owner[seeds[helper]] = helper
    centroid = np.zeros((helpers, 9), dtype=np.float32)  # position, colour, normal
    alive = np.ones(helpers, dtype=np.bool_)
    start = np.zeros(helpers + 1, dtype=np.int64)
    members = np.empty(count, dtype=np.int32)
    for _ in range(rounds):
        # The voxels each supervoxel holds at the round's start, by owner (a counting sort).
        start[:] = 0
        for voxel in range(count):
            if owner[voxel] >= 0:
                start[owner[voxel] + 1] += 1
        for helper in range(helpers):
            start[helper + 1] += start[helper]
        fill = start[:-1].copy()
        for voxel in range(count):
            if owner[voxel] >= 0:
                members[fill[owner[voxel]]] = voxel
                fill[owner[voxel]] += 1
        changed = False
        for helper in range(helpers):
            if not alive[helper]:
                continue
            c = centroid[helper]
            # The voxels it still holds at its turn (those an earlier supervoxel took are no longer its leaves,
            # even if it takes them back in this turn), kept at the front of its part of ``members``.
            held = start[helper]
            for k in range(start[helper], start[helper + 1]):
                if owner[members[k]] == helper:
                    members[held] = members[k]
                    held += 1
            for k in range(start[helper], held):
                leaf = members[k]
                for j in range(indptr[leaf], indptr[leaf + 1]):
                    voxel = indices[j]
                    if owner[voxel] == helper:
                        continue
                    spatial = np.float32(np.sqrt((c[0] - xyz[voxel, 0]) ** 2 + (c[1] - xyz[voxel, 1]) ** 2
                                                 + (c[2] - xyz[voxel, 2]) ** 2)) / seed_resolution
                    color = np.float32(np.sqrt((c[3] - rgb[voxel, 0]) ** 2 + (c[4] - rgb[voxel, 1]) ** 2
                                               + (c[5] - rgb[voxel, 2]) ** 2)) / np.float32(255.0)
                    cosine = np.float32(1.0) - abs(c[6] * normals[voxel, 0] + c[7] * normals[voxel, 1]
                                                   + c[8] * normals[voxel, 2])
                    cost = cosine * normal_importance + color * color_importance + spatial * spatial_importance
                    if cost < distance[voxel]:  # NaN (a voxel or centroid without a normal) never takes
                        distance[voxel] = cost
                        owner[voxel] = helper
                        changed = True
        if not changed:  # the same owners and centroids: every later round would be this one again
            break
        figures, size = centroids_of(owner, helpers, xyz, rgb, normals)
        for helper in range(helpers):
            if size[helper] == 0:  # empty: PCL erases the helper
                alive[helper] = False
            else:
                centroid[helper] = figures[helper]
    return owner


@compiled
def centroids_of(owner, count, xyz, rgb, normals):
    """PCL's updateCentroid for each of ``count`` supervoxels (``owner``: each voxel's, -1 for none): the mean
    position (columns 0-2) and colour (3-5) of its voxels and the normalised sum of their normals (6-8; a zero sum
    stays zero, as Eigen's normalize() leaves it, and a NaN one NaN), summed in float64 in voxel order; and the
    number of voxels of each (a supervoxel without any gets zeros)."""
    figures = np.zeros((count, 9))
    size = np.zeros(count, dtype=np.int64)
    for voxel in range(len(owner)):
        helper = owner[voxel]
        if helper < 0:
            continue
        size[helper] += 1
        for axis in range(3):
            figures[helper, axis] += xyz[voxel, axis]
            figures[helper, 3 + axis] += rgb[voxel, axis]
            figures[helper, 6 + axis] += normals[voxel, axis]
    for helper in range(count):
        length = np.sqrt(figures[helper, 6] ** 2 + figures[helper, 7] ** 2 + figures[helper, 8] ** 2)
        for axis in range(6):
            figures[helper, axis] /= max(size[helper], 1)
        if length > 0:
            for axis in range(6, 9):
                figures[helper, axis] /= length
    return figures, size


@compiled
def smallest_eigenvectors(covariances):
    """The unit eigenvector of the smallest eigenvalue of each symmetric 3 x 3 matrix of ``covariances`` (V, 3, 3),
    and its three eigenvalues in increasing order (V, 3), in closed form as PCL's eigen33 computes them (the roots
    of the characteristic cubic, then the longest cross product of two rows of M - lambda I); the vector is NaN
    where that cross product is zero (a neighbourhood on a line or a point)."""
    count = len(covariances)
    vectors = np.empty((count, 3))
    values = np.empty((count, 3))
    s = np.empty((3, 3))
    for index in range(count):
        scale = 0.0
        for row in range(3):
            for column in range(3):
                scale = max(scale, abs(covariances[index, row, column]))
        if scale <= np.finfo(np.float64).tiny:
            scale = 1.0
        for row in range(3):
            for column in range(3):
                s[row, column] = covariances[index, row, column] / scale
        low, middle, high = _characteristic_roots(s)
        values[index, 0], values[index, 1], values[index, 2] = low * scale, middle * scale, high * scale
        for k in range(3):
            s[k, k] -= low
        # The longest of the cross products of the rows of M - lambda I (the first of equals, as PCL's order).
        best_length = -1.0
        for first in range(2):
            for second in range(first + 1, 3):
                x = s[first, 1] * s[second, 2] - s[first, 2] * s[second, 1]
                y = s[first, 2] * s[second, 0] - s[first, 0] * s[second, 2]
                z = s[first, 0] * s[second, 1] - s[first, 1] * s[second, 0]
                length = x * x + y * y + z * z
                if length > best_length:
                    best_length = length
                    vectors[index, 0], vectors[index, 1], vectors[index, 2] = x, y, z
        norm = np.sqrt(best_length)
        for k in range(3):
            vectors[index, k] /= norm
    return vectors, values


@compiled
def _characteristic_roots(m):
    """The eigenvalues of the symmetric 3 x 3 matrix ``m``, increasing (PCL's computeRoots)."""
    c0 = (m[0, 0] * m[1, 1] * m[2, 2] + 2.0 * m[0, 1] * m[0, 2] * m[1, 2] - m[0, 0] * m[1, 2] ** 2
          - m[1, 1] * m[0, 2] ** 2 - m[2, 2] * m[0, 1] ** 2)
    c1 = (m[0, 0] * m[1, 1] - m[0, 1] ** 2 + m[0, 0] * m[2, 2] - m[0, 2] ** 2 + m[1, 1] * m[2, 2]
          - m[1, 2] ** 2)
    c2 = m[0, 0] + m[1, 1] + m[2, 2]
    if abs(c0) < np.finfo(np.float64).eps:  # one root is zero: a quadratic
        return _quadratic_roots(c2, c1)
    c2_over_3 = c2 / 3.0
    alpha_over_3 = min((c1 - c2 * c2_over_3) / 3.0, 0.0)
    half_b = 0.5 * (c0 + c2_over_3 * (2.0 * c2_over_3 * c2_over_3 - c1))
    q = min(half_b * half_b + alpha_over_3 ** 3, 0.0)
    rho = np.sqrt(-alpha_over_3)
    theta = np.arctan2(np.sqrt(-q), half_b) / 3.0
    cos_theta, sin_theta = np.cos(theta), np.sin(theta)
    a = c2_over_3 + 2.0 * rho * cos_theta
    b = c2_over_3 - rho * (cos_theta + np.sqrt(3.0) * sin_theta)
    c = c2_over_3 - rho * (cos_theta - np.sqrt(3.0) * sin_theta)
    if a > b:
        a, b = b, a
    if b > c:
        b, c = c, b
    if a > b:
        a, b = b, a
    if a <= 0.0:  # a covariance has no negative eigenvalue: rounding; solve as PCL does
        return _quadratic_roots(c2, c1)
    return a, b, c


@compiled
def _quadratic_roots(b, c):
    """0 and the roots of x**2 - b x + c, increasing (PCL's computeRoots2)."""
    root = np.sqrt(max(b * b - 4.0 * c, 0.0))
    return 0.0, 0.5 * (b - root), 0.5 * (b + root)


@compiled
def bin_points(points, colors, finite, corner, resolution, dims, table):
    """The points' voxels, in one pass over the points and one over the voxels (numpy needs a sort for the first).

    ``points``, ``colors`` (N, 3, float64), ``finite`` (N,): which points count; a voxel's key is
    ``floor((p - corner) / resolution) + 1`` per axis, its number ``(x * dims[1] + y) * dims[2] + z``; ``table``:
    -1 for each of the ``dims`` cells (filled in here: the voxel index of each occupied cell). Returns the voxel of
    each point (-1 if not finite), the occupied cell numbers (increasing: the voxels' order), the mean position and
    colour of each voxel (sums in point order) and the 26-neighbourhood with the voxel itself as CSR arrays."""
    count = len(points)
    codes = np.full(count, -1, dtype=np.int64)
    firsts = np.empty(count, dtype=np.int64)
    occupied = 0
    for index in range(count):
        if not finite[index]:
            continue
        x = np.int64(np.floor((points[index, 0] - corner[0]) / resolution)) + 1
        y = np.int64(np.floor((points[index, 1] - corner[1]) / resolution)) + 1
        z = np.int64(np.floor((points[index, 2] - corner[2]) / resolution)) + 1
        code = (x * dims[1] + y) * dims[2] + z
        codes[index] = code
        if table[code] == -1:
            table[code] = 0
            firsts[occupied] = code
            occupied += 1
    cells = np.sort(firsts[:occupied])
    for voxel in range(occupied):
        table[cells[voxel]] = voxel
    voxel_of_point = np.full(count, -1, dtype=np.int64)
    sums = np.zeros((occupied, 6))
    weights = np.zeros(occupied)
    for index in range(count):
        if codes[index] < 0:
            continue
        voxel = table[codes[index]]
        voxel_of_point[index] = voxel
        weights[voxel] += 1.0
        for axis in range(3):
            sums[voxel, axis] += points[index, axis]
            sums[voxel, 3 + axis] += colors[index, axis]
    for voxel in range(occupied):
        for column in range(6):
            sums[voxel, column] /= weights[voxel]
    indptr = np.zeros(occupied + 1, dtype=np.int64)
    indices = np.empty(27 * occupied, dtype=np.int32)
    edges = 0
    for voxel in range(occupied):
        for dx in range(-1, 2):  # increasing cell numbers, so each voxel's neighbours in increasing index
            for dy in range(-1, 2):
                for dz in range(-1, 2):
                    other = table[cells[voxel] + (dx * dims[1] + dy) * dims[2] + dz]
                    if other >= 0:
                        indices[edges] = other
                        edges += 1
        indptr[voxel + 1] = edges
    return voxel_of_point, cells, sums[:, :3].copy(), sums[:, 3:].copy(), indptr, indices[:edges].copy()


@compiled
def seed_octree_corner(points, resolution, epsilon):
    """The lower corner of the search octree PCL grows while adding ``points`` (M, 3, metres) in turn
    (adoptBoundingBoxToPoint): a cube of two cells of ``resolution`` centred on the first point, doubled towards
    each later point outside it (its upper bound ``epsilon`` short of the cube once grown)."""
    low = points[0] - resolution
    side = 2.0 * resolution
    high = low + side
    for index in range(len(points)):
        point = points[index]
        while (point < low).any() or (point >= high).any():
            for axis in range(3):
                if not point[axis] >= high[axis]:
                    low[axis] -= side
            side *= 2.0
            high = low + side - epsilon
    return low
