"""Grounding a permitted action's primitives in point clouds: the rotation R and translation p of each move(object, T).

Frames and units: the cloud frame (one frame for all objects), metres. The object's reference pose has the identity
orientation and sits at its centroid (mean of its points); T = (R, p) is applied to that pose, so the commanded hand
pose is rotation R at position centroid + p, both in the cloud frame. R holds the end-effector's axes as columns:
tool z = -a points from the hand into the object, tool x as :func:`geometry.transforms.matrix_from_approach` chooses
(the cloud frame's x made perpendicular, or its y when x is along the approach).

A primitive is read by attribute only: ``name`` (str), ``role`` (str or None), ``object`` (object id or None) and
``transform`` (None, or with ``name`` (str), ``direction`` and ``offset`` (metres)). The transform's ``direction``:
"object" p = 0 (reach the object); "approach" p = offset * a, a the unit approach direction from the object towards
the free side the hand comes from (pre-grasp); "up" p = offset * up; "push" p = -offset * a, through the object away
from the hand. A move without a transform is grounded as "object". Other primitives pass through with no transform.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from geometry.directions import DEFAULT_K, DEFAULT_RADIUS, Directions, approach_directions, best_side_approach
from geometry.transforms import matrix_from_approach, unit_vector
from geometry.voxels import DEFAULT_VOXEL
from reasoner.errors import CloudError
from reasoner.grounding import APPROACHES, OFFSET_DIRECTIONS, Vector

Matrix = tuple[Vector, Vector, Vector]


@dataclass(frozen=True)
class GroundedPrimitive:
    """One primitive with its geometry: for a move, ``rotation`` (3 x 3 nested tuples, columns = tool axes),
    ``translation`` p (metres), ``approach`` a (unit) and the object's reference ``position`` (centroid, metres), all in
    the cloud frame; ``None`` for primitives that are not moves."""

    name: str
    role: str | None
    object: str | None
    transform: str | None
    rotation: Matrix | None
    translation: Vector | None
    approach: Vector | None
    position: Vector | None

    @property
    def rotation_matrix(self) -> np.ndarray | None:
        """``rotation`` as a (3, 3) numpy array."""
        return None if self.rotation is None else np.array(self.rotation)

    @property
    def target(self) -> Vector | None:
        """Where the hand goes: ``position + translation`` (metres, cloud frame)."""
        if self.position is None or self.translation is None:
            return None
        return _vector(np.add(self.position, self.translation))


def ground_primitives(primitives: Iterable[Any], clouds: Mapping[str, np.ndarray], *,
                      up: Sequence[float] = (0.0, 0.0, 1.0), preferred: Sequence[float] = (0.0, 0.0, 1.0),
                      radius: float = DEFAULT_RADIUS, voxel: float = DEFAULT_VOXEL, k: int = DEFAULT_K,
                      seed: int = 0, directions: dict[str, Directions] | None = None,
                      approach: str = "above") -> tuple[GroundedPrimitive, ...]:
    """Ground ``primitives`` in order; each move's approach comes from :func:`approach_directions` for its object
    against the other objects of ``clouds`` ({object id: (N, 3) points, metres}) within ``radius`` metres.

    ``directions`` ({object id: Directions}) keeps the directions computed, so that calls with the same clouds and
    parameters share them; by default each call computes its own. ``approach`` is where the hand comes from (the
    action's ``aff:approachFrom``): "above", the free direction nearest to ``preferred`` (geometry.directions'
    choice rule), or "side", a horizontal line through the object free both ways (best_side_approach), for
    pushing and drawing along the support.
    """
    if approach not in APPROACHES:
        raise CloudError(f"unknown approach {approach!r} (one of {', '.join(APPROACHES)})")
    up = unit_vector(up, "up")
    found: dict[str, Directions] = {} if directions is None else directions
    grounded = []
    for primitive in primitives:
        name, role, target, transform = primitive.name, primitive.role, primitive.object, primitive.transform
        if name != "move":
            grounded.append(GroundedPrimitive(name, role, target, None, None, None, None, None))
            continue
        if target is None:
            raise CloudError("a move primitive names no object to move relative to")
        if target not in clouds:
            raise CloudError(f"move({target}, ...): {target} has no point cloud (the clouds are named "
                             f"{', '.join(sorted(clouds)) or 'nothing'}; a cloud's name is its object's id)")
        if target not in found:
            found[target] = approach_directions(clouds, target, radius=radius, voxel=voxel, k=k, seed=seed,
                                                preferred=preferred)
        around = found[target]
        a = around.approach if approach == "above" else best_side_approach(around, up)
        if a is None:
            raise CloudError(f"move({target}, ...): every direction around {target} is forbidden, no way to approach"
                             if approach == "above" else
                             f"move({target}, ...): no horizontal line through {target} is free both ways, no way to "
                             "push or draw it")
        kind, offset = ("object", 0.0) if transform is None else (transform.direction, float(transform.offset))
        if kind not in OFFSET_DIRECTIONS:
            raise CloudError(f"move({target}, ...): unknown transform direction {kind!r} (one of {', '.join(OFFSET_DIRECTIONS)})")
        if not np.isfinite(offset):
            raise CloudError(f"move({target}, ...): the offset must be a finite number of metres, got {offset}")
        p = {"object": np.zeros(3), "approach": offset * a, "up": offset * up, "push": -offset * a}[kind]
        R = matrix_from_approach(a)
        grounded.append(GroundedPrimitive(name, role, target, None if transform is None else transform.name,
                                          tuple(_vector(row) for row in R), _vector(p), _vector(a),
                                          _vector(around.voxels.centroid)))
    return tuple(grounded)


def _vector(values: Sequence[float]) -> Vector:
    return tuple(float(v) + 0.0 for v in values)  # + 0.0 turns -0.0 into 0.0

