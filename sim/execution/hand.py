"""The hand as the executor uses it: which of the arm's links count as the hand, when it touches an object, and the
hand rotations it may take for a grounded move.

World frame, metres; a rotation R (3, 3) holds the tool axes as columns, tool z from the hand into the object (minus
the grounded approach a), the fingers closing along tool y (``sim.robot.arm``).

The grounding fixes tool z; the turn about it is a choice (``matrix_from_approach`` takes tool x from the world's x).
From above, the executor tries the grounded R, its half turn (``grasp_rotations``: the two fingers are alike) and the
two quarter turns, so that the fingers can close along either horizontal axis of the object, whichever is clear of
its neighbours. From the side (pushing), the hand comes along the horizontal approach with its fingers closed into a
paddle (the two pads, 4 x 2 cm, at the TCP), the palm standing (tool y in the vertical plane of the approach) and tool
z tilted SIDE_TILT below the horizontal. Standing, the palm (15 cm along tool y, 6 cm along tool x, 5 to 9 cm
behind the TCP) is 6 cm wide across the push's way, so that it passes beside a neighbour that touches the main
(the yellow pedestal beside scene 2's apple), where a palm lying flat, 15 cm wide, swept it; the steep tilt lifts
the palm's lower end off the support and the wrist (the 5 cm link around A6, 17 cm behind the TCP) well above it.
The pads push along the approach, and a little down onto the support.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pybullet as p

from sim.robot.arm import Arm
from sim.robot.gripper import grasp_rotations
from sim.world.contacts import TOUCH_DISTANCE

#: Tool z below the horizontal for side approaches (radians). The pads' tips are then about 2.5 cm below the TCP, the
#: standing palm's lower end about 1 cm, clear of the support for objects whose centre is at least 3 cm above it;
#: pushes of the paper's scenes and of push_together.json succeed alike from 45 to 60 degrees (at 30 the palm's end
#: meets scene 2's green plate, at 40 the apple rolls off it).
SIDE_TILT = math.radians(50.0)
#: How far (m) the pads reach past the TCP along tool z (lwr4plus.urdf: 4 cm pads centred on it), and the gap (m)
#: their tips keep above a grasped object's bottom, so that the fingers never meet what it is put down on.
PAD_REACH = 0.02
GRASP_CLEARANCE = 0.005
#: Quarter turn about tool z: R @ QUARTER turns the fingers' closing axis by 90 degrees.
QUARTER = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def hand_contacts(arm: Arm, body: int, distance: float = TOUCH_DISTANCE) -> list:
    """pybullet's closest points (within ``distance`` metres) between ``body`` and the hand: every link of the arm
    but its base, which stands on the table."""
    return [point for point in p.getClosestPoints(arm.body, body, distance, physicsClientId=arm.client)
            if point[3] != -1]


def hand_touches(arm: Arm, body: int, distance: float = TOUCH_DISTANCE) -> bool:
    """Whether any link of the arm but its base is at most ``distance`` metres from ``body`` (or in it)."""
    return bool(hand_contacts(arm, body, distance))


def grasp_raise(rotation: np.ndarray, grasp_target: Sequence[float], bottom: float) -> float:
    """How far (m, up) to raise a grasp from above whose TCP would go to ``grasp_target`` (world frame) so that the
    pads' tips (PAD_REACH along tool z of ``rotation``) stay GRASP_CLEARANCE above the object's ``bottom`` (its
    lowest height, m): zero for an object taller than the pads, about 2.5 cm less its half height for a flat one (a
    lid), which the pads then hold by its upper part."""
    tip = float(np.asarray(grasp_target, dtype=float)[2] + PAD_REACH * np.asarray(rotation, dtype=float)[2, 2])
    return max(0.0, bottom + GRASP_CLEARANCE - tip)


def above_rotations(rotation: Sequence[Sequence[float]]) -> tuple[np.ndarray, ...]:
    """The hand rotations (3, 3) for a grounded ``rotation`` from above, in the order tried: the grounded one and its
    half turn (grasp_rotations), then its quarter turns."""
    rotation = np.asarray(rotation, dtype=float)
    return (*grasp_rotations(rotation), *grasp_rotations(rotation @ QUARTER))


def side_rotations(approach: Sequence[float], up: Sequence[float] = (0.0, 0.0, 1.0),
                   tilt: float = SIDE_TILT) -> tuple[np.ndarray, ...]:
    """The two hand rotations (3, 3) for pushing along -``approach`` (unit, horizontal, object towards the hand):
    tool z along -approach tilted ``tilt`` radians down, tool y in the vertical plane through the approach (the palm
    standing), either way round."""
    a, up = np.asarray(approach, dtype=float), np.asarray(up, dtype=float)
    level = a - (a @ up) * up
    level /= np.linalg.norm(level)
    z = -math.cos(tilt) * level - math.sin(tilt) * up
    y = up - (up @ z) * z
    y /= np.linalg.norm(y)
    first = np.column_stack([np.cross(y, z), y, z])
    return grasp_rotations(first)
