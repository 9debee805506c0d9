"""Names of perceived objects: ``table`` and ``segment_1``, ``segment_2``, ... left to right in the image, or the
names of a label source (each segment takes its points' majority label), made into valid object ids."""

from __future__ import annotations

import re
from typing import Mapping

import numpy as np

from reasoner.errors import CloudError
from reasoner.scene import HAND_ID
from reasoner.vocabulary import NAME_PATTERN


TABLE_ID = "table"




def object_names(point_group: np.ndarray, count: int, labels: np.ndarray | None,
                 label_names: Mapping[int, str] | None) -> tuple[list[str], list[str | None]]:
    """Ids and labels of the table (group 0 of ``point_group``, the (N,) group of each point, -1 none) and the
    objects (groups 1 to ``count`` - 1): from the label source (the label most of a group's points have, the
    smallest of a tie), else table, segment_N."""
    if labels is None:
        return [TABLE_ID] + [f"segment_{i}" for i in range(1, count)], [None] * count
    majority = _majority_labels(point_group, count, labels)
    ids, names = [], []
    for index in range(count):
        if index not in majority:
            ids.append(TABLE_ID if index == 0 else f"segment_{index}")
            names.append(None)
            continue
        value = majority[index]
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


#: Most (group, label) cells counted in one table; past it the pairs are counted by sorting them.
DENSE_CELLS = 10_000_000


def _majority_labels(point_group: np.ndarray, count: int, labels: np.ndarray) -> dict[int, int]:
    """Per group that has labelled points, the label most of them have (the smallest of a tie), from one count of
    the (group, label) pairs over all the points: a table of counts where the labels span a small range, else the
    pairs sorted."""
    known = (point_group >= 0) & (labels >= 0)
    groups, values = point_group[known].astype(np.int64), labels[known].astype(np.int64)
    if len(values) == 0:
        return {}
    low = int(values.min())
    span = int(values.max()) - low + 1
    if count * span <= DENSE_CELLS:
        table = np.bincount(groups * span + values - low, minlength=count * span).reshape(count, span)
        return {int(g): int(table[g].argmax()) + low for g in np.flatnonzero(table.sum(axis=1))}
    keys, votes = np.unique(groups * span + values - low, return_counts=True)  # sorted by group, then label
    majority: dict[int, tuple[int, int]] = {}  # group -> (its label, the points that have it)
    for key, vote in zip(keys.tolist(), votes.tolist()):
        group, value = divmod(key, span)
        if group not in majority or vote > majority[group][1]:
            majority[group] = (value + low, vote)
    return {group: value for group, (value, _) in majority.items()}


def _label_name(label: int, name: object) -> str:
    """``name``, the name of ``label`` that names a segment, or CloudError unless it is a non-empty string that does
    not make the object the id the reasoner keeps for the robot's hand (names of unused labels are never checked)."""
    if not isinstance(name, str) or not name:
        raise CloudError(f"label names: the name of label {label} must be a non-empty string, got {name!r}")
    if _identifier(name) == HAND_ID:
        raise CloudError(f"label names: label {label} is named {name!r}, but object id {HAND_ID!r} is kept for the "
                         "robot's hand; rename it")
    return name


def _identifier(label: str) -> str:
    """``label`` made into an object id matching [A-Za-z_][A-Za-z0-9_.-]*."""
    identifier = re.sub(r"[^A-Za-z0-9_.-]", "_", label)
    if not NAME_PATTERN.match(identifier):
        identifier = "_" + identifier
    return identifier
