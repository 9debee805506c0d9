"""Grounding a permitted action's primitives in point clouds: the rotation R and translation p of each move(object, T).

Frames and units: the cloud frame (one frame for all objects), metres. The object's reference pose has the identity
orientation and sits at its centroid (mean of its points); T = (R, p) is applied to that pose, so the commanded hand
pose is rotation R at position centroid + p, both in the cloud frame. One exception: a move "up" above another
object than the main (a place) is referred to a free spot on that object's top (its middle; on a large top, a table
or a board, the free spot nearest to the main: :func:`geometry.directions.place.place_spot`), approached straight
from above (nothing stands within the hand's radius of the spot to forbid it); only where there is no such spot do
the centroid and the direction method decide. R holds the end-effector's axes as columns:
tool z = -a points from the hand into the object, tool x as
:func:`geometry.directions.transforms.matrix_from_approach` chooses (the cloud frame's x made perpendicular, or its y
when x is along the approach). The result is one reasoner.grounding.GroundedStep per primitive.

A primitive is read by attribute only: ``index`` (int), ``text`` (str), ``name`` (str), ``object`` (object id or
None), ``role`` (optional: the one whose role is "main" names the main) and ``transform`` (None, or with ``name``
(str), ``direction`` and ``offset`` (metres)). The transform's ``direction``:
"object" p = 0 (reach the object); "approach" p = offset * a, a the unit approach direction from the object towards
the free side the hand comes from (pre-grasp); "up" p = offset * up; "push" p = -offset * a, through the object away
from the hand. A move without a transform is grounded as "object". Other primitives pass through with no transform."""

from __future__ import annotations

from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from geometry.arrays import unit_vector
from geometry.directions.clusters import DEFAULT_K
from geometry.directions.method import DEFAULT_RADIUS, Directions, approach_directions
from geometry.directions.place import place_spot
from geometry.directions.transforms import matrix_from_approach
from geometry.directions.voxels import DEFAULT_VOXEL
from reasoner.errors import CloudError
from reasoner.grounding import GroundedStep, Vector
from reasoner.model import transform_problem
from reasoner.vocabulary import APPROACHES


def ground_primitives(primitives: Iterable[Any], clouds: Mapping[str, np.ndarray], *,
                      up: Sequence[float] = (0.0, 0.0, 1.0), preferred: Sequence[float] = (0.0, 0.0, 1.0),
                      radius: float = DEFAULT_RADIUS, voxel: float = DEFAULT_VOXEL, k: int = DEFAULT_K,
                      seed: int = 0, directions: dict[str, Directions] | None = None,
                      approach: str = "above") -> tuple[GroundedStep, ...]:
    """Ground ``primitives`` (reasoner BoundPrimitive values, or anything with their attributes) in order; each
    move's approach comes from :func:`approach_directions` for its object against the other objects of ``clouds``
    ({object id: (N, 3) points, metres}) within ``radius`` metres. ``up`` and ``preferred`` are unit vectors (any
    length) in the clouds' frame.

    ``directions`` ({object id: Directions}) keeps the directions computed, so that calls with the same clouds and
    parameters share them; by default each call computes its own. ``approach`` is where the hand comes from (the
    action's ``aff:approachFrom``): "above", the free direction nearest to ``preferred`` (the direction method's
    choice rule), or "side", a horizontal direction free on the hand's side whose opposite leads towards no
    neighbour, nearest to the horizontal part of ``preferred`` where it has one (Directions.side_approach), for
    pushing and drawing along the support. The transforms come from the knowledge base, which has checked them.
    """
    if approach not in APPROACHES:
        raise CloudError(f"unknown approach {approach!r} (one of {', '.join(APPROACHES)})")
    up = unit_vector(up, "up")
    found: dict[str, Directions] = {} if directions is None else directions
    primitives = list(primitives)
    main = next((primitive.object for primitive in primitives if getattr(primitive, "role", None) == "main"), None)
    grounded = []
    for primitive in primitives:
        target, transform = primitive.object, primitive.transform
        if primitive.name != "move":
            grounded.append(GroundedStep(primitive.index, primitive.text, None, None, None, None))
            continue
        if target is None:
            raise CloudError("a move primitive names no object to move relative to")
        if target not in clouds:
            raise CloudError(f"move({target}, ...): {target} has no point cloud (the clouds are named "
                             f"{', '.join(sorted(clouds)) or 'nothing'}; a cloud's name is its object's id)")
        kind, offset = ("object", 0.0) if transform is None else (transform.direction, transform.offset)
        problem = transform_problem(kind, offset)
        if problem:
            raise CloudError(f"move({target}, ...): {problem}")
        spot = (place_spot(clouds, target, main, up, radius)
                if kind == "up" and main is not None and target != main and main in clouds else None)
        if spot is not None:  # nothing stands within the hand's radius of the spot: straight down onto it
            a, position = up, spot
        else:
            if target not in found:
                found[target] = approach_directions(clouds, target, radius=radius, voxel=voxel, k=k, seed=seed,
                                                    preferred=preferred)
            around = found[target]
            a = around.approach if approach == "above" else around.side_approach(up, preferred=preferred)
            if a is None:
                raise CloudError(f"move({target}, ...): every direction around {target} is forbidden, no way to "
                                 "approach" if approach == "above" else
                                 f"move({target}, ...): no horizontal direction to {target} is free on the hand's "
                                 "side without the object moving towards a neighbour on the other, no way to push or "
                                 "draw it")
            position = around.voxels.centroid
        p = {"object": np.zeros(3), "approach": offset * a, "up": offset * up, "push": -offset * a}[kind]
        grounded.append(GroundedStep(primitive.index, primitive.text,
                                     tuple(_vector(row) for row in matrix_from_approach(a)), _vector(p), _vector(a),
                                     _vector(position)))
    return tuple(grounded)


def _vector(values: Sequence[float]) -> Vector:
    return tuple(float(v) + 0.0 for v in values)  # + 0.0 turns -0.0 into 0.0
