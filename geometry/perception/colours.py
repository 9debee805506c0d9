"""Objects told apart by colour, after the geometry (docs/perception.md, "Colour"): LCCP joins two touching objects
where their surfaces meet smoothly from the camera's view, and a segment's edge takes in a strip of its neighbour;
where the colours say otherwise, the segment is cut in two.

Each object's points (those bright enough to have a colour: r + g + b above ``dark``) are placed by their
chromaticity (r, g) / (r + g + b), which a face's shading scales away, and split in two along the chromaticity's
main axis where the two sides' variance between them is largest (Otsu's threshold on that axis). The split stands
when the two sides' means differ by at least ``min_difference`` and by ``fisher`` times their variances (Fisher's
ratio). The smaller side is then placed: with the neighbouring object (one with a point within ``adjacent`` of it)
whose median colour is its own (the strip of a neighbour); failing that, if it is of two colours itself, it is split
again and each part placed (at most ``PIECE_SPLITS`` times); failing that, with the table when it has the table's
colour and lies within ``table_height`` of the plane (a strip of the table); failing that, as an object of its own
(two objects LCCP joined). Its points more than ``stray`` from its median colour stay where they were. An object
of several colours is split too (a limitation: a mug with a coloured band), which ``PerceptionParams(colour=None)``
turns off.

Written here: it is a few numpy reductions per object (no library splits a segment by colour this way).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.arrays import box_corners, in_box, kd_tree
from geometry.perception.table_plane import Plane


#: The table's colour is the median of at most about this many of its points (evenly strided).
TABLE_SAMPLE = 4096
#: How many times a piece split off an object may be split again before it is placed (a strip of the table and
#: of a neighbour together).
PIECE_SPLITS = 2


@dataclass(frozen=True)
class ColourParams:
    """When an object is split by colour (module docstring): ``fisher`` ratio, ``min_difference`` and ``stray`` in
    chromaticity, ``dark`` (r + g + b, 0-765), ``adjacent`` m, ``table_height`` m; ``min_points`` per side."""

    fisher: float = 12.0
    min_difference: float = 0.04
    stray: float = 0.1
    dark: float = 60.0
    adjacent: float = 0.015
    table_height: float = 0.02
    min_points: int = 50


def split_by_colour(points: np.ndarray, colors: np.ndarray, point_group: np.ndarray, plane: Plane,
                    params: ColourParams = ColourParams(), only: np.ndarray | None = None) -> np.ndarray:
    """(N,) the groups of ``point_group`` (0 the table, 1, 2, ... the objects, -1 none) with each object split by
    colour where its colours say it is two (module docstring), or only the objects ``only`` (group numbers; None:
    all); new objects are numbered after the others. ``points`` (N, 3) and ``plane`` are in one frame, ``colors``
    (N, 3) 0-255."""
    result = point_group.copy()
    count = int(point_group.max(initial=0))
    if count == 0:
        return result
    objects = np.flatnonzero(point_group > 0)
    # the points of each object from one sort; colours only where they are asked (a frame is mostly table)
    order = objects[np.argsort(point_group[objects], kind="stable")]
    sizes = np.bincount(point_group[objects], minlength=count + 1)
    ends = np.cumsum(sizes)
    members = {group: order[ends[group] - sizes[group]:ends[group]] for group in range(1, count + 1)}
    table = np.flatnonzero(point_group == 0)
    table = table[::max(1, len(table) // TABLE_SAMPLE)]
    asked = np.concatenate([objects, table])
    rgb = np.asarray(colors[asked], dtype=float)
    total = np.zeros(len(points))
    total[asked] = rgb[:, 0] + rgb[:, 1] + rgb[:, 2]
    chroma = np.zeros((len(points), 2))
    chroma[asked] = rgb[:, :2] / np.maximum(total[asked], 1.0)[:, None]
    table = table[total[table] > params.dark]
    table_colour = np.median(chroma[table], axis=0) if len(table) else None
    new_groups = iter(range(count + 1, len(points) + count + 2))
    known: dict[int, tuple] = {}  # group -> (median colour, low corner, high corner), until its points change

    def place(piece: np.ndarray, group: int, splits: int) -> None:
        """Give ``piece`` (split off ``group``) to the neighbour of its colour; failing that, split it again
        when it is of two colours itself; failing that, to the table or to an object of its own."""
        colour = np.median(chroma[piece], axis=0)
        target = _neighbour_of_colour(points, chroma, members, known, piece, colour, group, params)
        if target is None and splits:
            again = _two_colours(chroma, piece, total[piece] > params.dark, params)
            if again is not None:
                for part in again:
                    place(part, group, splits - 1)
                return
        if target is None:
            low = np.median(np.abs(plane.signed_distance(points[piece]))) < params.table_height
            target = 0 if low and table_colour is not None \
                and np.linalg.norm(colour - table_colour) < params.min_difference / 2 else next(new_groups)
        piece = piece[np.linalg.norm(chroma[piece] - colour, axis=1) < params.stray]  # strays stay
        result[piece] = target
        members[group] = members[group][result[members[group]] == group]
        known.pop(group, None)
        if target:
            members[target] = np.concatenate([members.get(target, piece[:0]), piece])
            known.pop(target, None)

    for group in range(1, count + 1) if only is None else sorted(int(g) for g in only if 0 < g <= count):
        sides = _two_colours(chroma, members[group], total[members[group]] > params.dark, params)
        if sides is not None:
            place(min(sides, key=len), group, PIECE_SPLITS)
    return result


def _two_colours(chroma: np.ndarray, members: np.ndarray, bright: np.ndarray,
                 params: ColourParams) -> tuple[np.ndarray, np.ndarray] | None:
    """``members`` (point indices of one object) in two by colour, or None when their colours are one."""
    fitted = members[bright]
    if len(fitted) < 2 * params.min_points:
        return None
    centre = chroma[fitted].mean(axis=0)
    offsets = chroma[fitted] - centre
    _, vectors = np.linalg.eigh(offsets.T @ offsets)
    axis = vectors[:, -1]
    along = np.sort(offsets @ axis)
    count = len(along)
    sums = np.cumsum(along)
    below = np.arange(1, count)
    mean_low, mean_high = sums[:-1] / below, (sums[-1] - sums[:-1]) / (count - below)
    between = below * (count - below) * (mean_low - mean_high) ** 2
    first, last = params.min_points - 1, count - params.min_points
    if last <= first:
        return None
    cut = first + int(np.argmax(between[first:last]))
    threshold = (along[cut] + along[cut + 1]) / 2
    low, high = along[:cut + 1], along[cut + 1:]
    difference = high.mean() - low.mean()
    if difference < params.min_difference or difference ** 2 < params.fisher * (low.var() + high.var()):
        return None
    side = (chroma[members] - centre) @ axis > threshold
    if side.sum() < params.min_points or (~side).sum() < params.min_points:  # ties at the threshold (colours are
        return None                                                          # whole numbers): no clean cut
    return members[~side], members[side]


def _neighbour_of_colour(points: np.ndarray, chroma: np.ndarray, members: dict, known: dict, piece: np.ndarray,
                         colour: np.ndarray, own: int, params: ColourParams) -> int | None:
    """The object (not ``own``; ``members``: the points of each, the table not among them) with a point within
    ``adjacent`` of ``piece`` whose median colour is nearest ``colour``, if nearer than half ``min_difference``;
    None otherwise. ``known`` keeps each object's median colour and box corners between calls."""
    low, high = box_corners(points[piece])
    low, high = low - params.adjacent, high + params.adjacent
    tree = None
    best, best_distance = None, params.min_difference / 2
    for group, inside in sorted(members.items()):
        if group == own or not len(inside):
            continue
        if group not in known:
            known[group] = (np.median(chroma[inside], axis=0), *box_corners(points[inside]))
        median, group_low, group_high = known[group]
        if np.any(group_low > high) or np.any(group_high < low):
            continue  # too far to touch the piece
        distance = float(np.linalg.norm(median - colour))
        if distance >= best_distance:
            continue
        near = points[inside[in_box(points[inside], low, high)]]
        if not len(near):
            continue
        tree = kd_tree(points[piece]) if tree is None else tree
        found, _ = tree.query(near, distance_upper_bound=params.adjacent)
        if np.isfinite(found).any():
            best, best_distance = int(group), distance
    return best
