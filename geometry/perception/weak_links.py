"""Splitting a segment where LCCP joined two objects through one or two convex connections among concave ones.

LCCP joins two supervoxels when their single connection looks convex, and a segment is everything so joined. Where
three surfaces meet (two touching boxes and the table, or a box's top and its neighbour's front), the centroids
and normals of two patches that share no edge can pass the convexity and sanity tests, in PCL as here, so one
stray convex connection joins two objects whose other adjacencies are all concave. This step, after LCCP, looks
for such weak links: a segment's graph of convex connections (weight 1; its other adjacencies, weight
``concave_weight``, only keep the graph connected) is bisected spectrally (the sign sweep of the Fiedler vector of
its normalised Laplacian, minimising the conductance, with at least ``min_part_size`` supervoxels on each side),
and the cut is made when at most ``max_link_edges`` convex connections cross it and they are at most
``max_link_fraction`` of all the adjacencies across it. The parts are bisected again until no cut is made.

No library offers this test; the spectral bisection is a few lines of numpy (``numpy.linalg.eigh`` on graphs of a
few hundred supervoxels at most), so it is written here rather than through networkx's slower Python graphs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigh

from reasoner.errors import CloudError


@dataclass(frozen=True)
class WeakLinkParams:
    """Parameters of the weak-link split (see the module docstring); sizes in supervoxels."""

    max_link_edges: int = 2
    max_link_fraction: float = 0.5
    min_part_size: int = 5
    concave_weight: float = 0.1

    def __post_init__(self) -> None:
        if int(self.max_link_edges) != self.max_link_edges or self.max_link_edges < 0:
            raise CloudError("weak links: max_link_edges must be a non-negative whole number")
        if int(self.min_part_size) != self.min_part_size or self.min_part_size < 1:
            raise CloudError("weak links: min_part_size must be a positive whole number of supervoxels")
        if not 0 <= self.max_link_fraction <= 1:
            raise CloudError("weak links: max_link_fraction must lie in [0, 1]")
        if not (np.isfinite(self.concave_weight) and self.concave_weight > 0):
            raise CloudError("weak links: concave_weight must be a positive number")


def split_weak_links(component: np.ndarray, edges: np.ndarray, convex: np.ndarray,
                     params: WeakLinkParams = WeakLinkParams(), skip: tuple[int, ...] = (0,)) -> np.ndarray:
    """``component`` (S,) labels of the supervoxels with every weakly linked segment split into parts (new labels
    after the largest); ``edges`` (E, 2) the supervoxel adjacencies, ``convex`` (E,) whether each is a convex
    connection; labels in ``skip`` (the table) are left whole."""
    if params.max_link_edges == 0:
        return component
    component = component.copy()
    pending = [label for label in np.unique(component) if label not in skip]
    while pending:
        label = pending.pop()
        members = np.flatnonzero(component == label)
        if len(members) < 2 * params.min_part_size:
            continue
        side = _bisect(members, edges, convex, params)
        if side is None:
            continue
        new = int(component.max()) + 1
        component[members[side]] = new
        pending += [label, new]
    return component


def _bisect(members: np.ndarray, edges: np.ndarray, convex: np.ndarray, params: WeakLinkParams):
    """The (len(members),) boolean side of an accepted weak cut of the supervoxels ``members``, or None."""
    index = np.full(int(edges.max(initial=members.max())) + 1, -1)
    index[members] = np.arange(len(members))
    a, b = index[edges[:, 0]], index[edges[:, 1]]
    inside = (a >= 0) & (b >= 0)
    a, b, is_convex = a[inside], b[inside], convex[inside]
    count = len(members)
    weights = np.where(is_convex, 1.0, params.concave_weight)
    adjacency = np.zeros((count, count))
    np.add.at(adjacency, (a, b), weights)
    adjacency += adjacency.T
    degree = adjacency.sum(axis=1)
    if (degree == 0).any():  # a supervoxel joined by no adjacency here: not a graph to bisect
        return None
    scale = 1.0 / np.sqrt(degree)
    laplacian = np.eye(count) - scale[:, None] * adjacency * scale[None, :]
    # Only the two smallest eigenpairs (LAPACK's dsyevr): the Fiedler vector is the second.
    _, vectors = eigh(laplacian, subset_by_index=[0, 1])
    order = np.argsort(vectors[:, 1] * scale, kind="stable")
    rank = np.empty(count, dtype=int)
    rank[order] = np.arange(count)
    # Sweep: the cut after the first k of the order crosses the edges with one end among them and one beyond.
    low, high = np.minimum(rank[a], rank[b]), np.maximum(rank[a], rank[b])
    cut = np.zeros(count + 1)
    np.add.at(cut, low + 1, weights)
    np.add.at(cut, high + 1, -weights)
    cut = np.cumsum(cut)[1:count]  # cut[k - 1]: the first k supervoxels against the rest
    volume = np.cumsum(degree[order])[:-1]
    conductance = cut / np.minimum(volume, degree.sum() - volume)
    k = np.arange(1, count)
    allowed = (k >= params.min_part_size) & (count - k >= params.min_part_size)
    if not allowed.any():
        return None
    best = int(k[allowed][np.argmin(conductance[allowed])])
    side = rank < best
    across = side[a] != side[b]
    links = int((across & is_convex).sum())
    if links > params.max_link_edges or links > params.max_link_fraction * int(across.sum()):
        return None
    return side
