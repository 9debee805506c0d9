"""The sphere of directions (step 6 of the direction method): an even sampling, the forbidden half-spheres around
axes, and the two approach rules (from above: the free direction nearest the preferred one; from the side: a
horizontal direction free on the hand's side, leading towards no neighbour on the object's). Unit vectors in the
clouds' frame, pointing away from the main object."""

from __future__ import annotations

from functools import lru_cache

import numpy as np


#: Directions in the sphere sampling (about 2 degrees apart).
DEFAULT_SAMPLES = 10_000


#: Degrees next to a half-sphere's rim that count as free.
DEFAULT_RIM = 10.0


#: A neighbour whose direction is within this many degrees of straight down is one the main object rests on.
BELOW = 45.0


#: Degrees towards a neighbour beside it that a pushed object may move past it (about the sphere sampling's spacing).
PAST = 3.0


#: Side approaches within this many degrees (about up) of the nearest one's angle to the preferred side count as
#: equally near (so that lines across the preferred side are chosen between by their margins alone).
PREFERENCE_BAND = 10.0


#: Degrees from the horizontal plane within which a side approach may lie.
SIDE_TOLERANCE = 10.0


def fibonacci_sphere(count: int) -> np.ndarray:
    """``count`` unit vectors (count, 3) spread evenly over the sphere (Fibonacci lattice), deterministic."""
    index = np.arange(count) + 0.5
    z = 1 - 2 * index / count
    ring = np.sqrt(1 - z * z)
    angle = np.pi * (1 + 5**0.5) * index
    return np.column_stack([ring * np.cos(angle), ring * np.sin(angle), z])


@lru_cache(maxsize=8)
def sphere_sampling(count: int) -> np.ndarray:
    """The read-only Fibonacci sampling of ``count`` directions, computed once per count."""
    sphere = fibonacci_sphere(count)
    sphere.setflags(write=False)
    return sphere


def forbidden_mask(directions: np.ndarray, axes: np.ndarray, rim: float) -> np.ndarray:
    """For unit ``directions`` (S, 3): whether each lies in the half-sphere around one of the unit ``axes`` (m, 3),
    less a band of ``rim`` degrees at the rim."""
    if len(axes) == 0:
        return np.zeros(len(directions), dtype=bool)
    return (axes @ directions.T).max(axis=0) > np.sin(np.radians(rim))  # (m, S): twice as fast as any() over (S, m)


def best_approach(sphere: np.ndarray, forbidden: np.ndarray, axes: np.ndarray, preferred: np.ndarray,
                  rim: float) -> np.ndarray | None:
    """The choice rule: ``preferred`` if free, else the free sample nearest to it, else ``None`` (unit vectors)."""
    if not forbidden_mask(preferred[None], axes, rim)[0]:
        return preferred.copy()
    if forbidden.all():
        return None
    score = np.where(forbidden, -np.inf, sphere @ preferred)
    return sphere[int(np.argmax(score))].copy()


def best_side_approach(sphere: np.ndarray, forbidden: np.ndarray, axes: np.ndarray, towards: np.ndarray,
                       up: np.ndarray, rim: float, tolerance: float = SIDE_TOLERANCE,
                       preferred: np.ndarray | None = None) -> np.ndarray | None:
    """The side approach rule, for pushing and drawing: of the free sample directions within ``tolerance`` degrees of
    the plane perpendicular to ``up`` (unit, cloud frame) whose opposite leads towards no neighbour (the hand comes
    from the free side and moves the object to the other), of those about as near to ``preferred``'s horizontal part as
    the nearest (within PREFERENCE_BAND degrees; all when it has none: None or vertical), the one whose line keeps
    farthest from every forbidden half-sphere; ``None`` if there is no such direction.

    The hand's side must be free as the paper's half-spheres say (``forbidden``, around the m cluster ``axes``); the
    object's side is checked against each neighbour's direction ``towards`` (n, 3, unit: the mean of its cluster
    axes): the object, moving along the opposite of the approach, must not come nearer to a neighbour (by more than
    PAST degrees; it may move down by up to ``rim`` degrees towards one within BELOW degrees of straight down, its
    support). Why not the half-spheres both ways: a round object's near side fans its cluster axes out by 20 degrees
    or more, and their half-spheres then forbid the lines along its support and past an object it touches, though
    sliding along the support is what a push does, and sliding along the neighbour parts them (push apart).
    ``sphere``, ``forbidden`` and ``rim`` as for :func:`best_approach`."""
    level = np.abs(sphere @ up) <= np.sin(np.radians(tolerance))
    # Towards a neighbour below (what the object rests on) the object may move down by up to the rim, as the hand
    # from slightly above presses it onto its support; towards any other neighbour only by the sampling's spacing.
    limit = np.sin(np.radians(np.where(towards @ up < -np.cos(np.radians(BELOW)), rim, PAST)))
    own_side = (-sphere @ towards.T - limit).max(axis=1) if len(towards) else np.full(len(sphere), -1.0)
    candidates = level & ~forbidden & (own_side <= 0)
    if not candidates.any():
        return None
    # The line farthest from every forbidden half-sphere, both ways; with nothing near, the most horizontal.
    score = -np.abs(sphere @ axes.T).max(axis=1) if len(axes) else -np.abs(sphere @ up)
    flat = np.zeros(3) if preferred is None else preferred - (preferred @ up) * up
    if np.linalg.norm(flat) > 1e-9:  # of the candidates about as near to the preferred side as the nearest, the widest
        level_part = sphere - np.outer(sphere @ up, up)  # the angle about up, whatever the tilt
        cosine = level_part @ (flat / np.linalg.norm(flat)) / np.maximum(np.linalg.norm(level_part, axis=1), 1e-12)
        angle = np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
        candidates &= angle <= angle[candidates].min() + PREFERENCE_BAND
    return sphere[int(np.argmax(np.where(candidates, score, -np.inf)))].copy()
