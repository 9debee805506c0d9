"""A simulation scene loaded into a pybullet client: the table as a fixed box whose top face is z = 0, each object
as a body with its collision and visual shape, mass and friction; and the settling of the world until it is at rest.

World frame: metres, z up, gravity 9.81 m/s^2 along -z, pybullet's time step (1/240 s), SOLVER_ITERATIONS.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from contextlib import contextmanager

import numpy as np
import pybullet as p

from reasoner.errors import SimulationError
from reasoner.inputs import check_type, shown

from .contacts import contacts
from .simscene import TABLE_ID, SimObject, SimScene, Table

GRAVITY = 9.81
#: Iterations of pybullet's contact solver a step (its default is 50). At 20 a step of the paper's scene 2 with the
#: arm at rest took 159 us instead of 244 (measured here), and the settled contact graphs, the grasps and every
#: execution of the tests come out as they do at 50.
SOLVER_ITERATIONS = 20
#: Rolling and spinning friction (m: the lever arm of the resisting torque per newton of normal force) of round
#: things (spheres, cylinders), which otherwise roll or spin forever on the slightest push.
ROLLING_FRICTION = 0.002
SPINNING_FRICTION = 0.002
#: Deepest interpenetration (m) of two bodies at the start that is no overlap: the physics resolves it quietly.
OVERLAP_TOLERANCE = 0.001
#: Speeds below which the world is at rest: linear (m/s) and angular (rad/s).
REST_SPEED = 0.001
REST_SPIN = 0.01
#: Segments around a round thing's visual mesh: at 64 a sphere's faces lie within 0.2 % of its radius inside it.
VISUAL_SEGMENTS = 64
#: Steps between two checks of the speeds while settling (0.1 s).
CHECK_EVERY = 24


@contextmanager
def physics_client() -> Iterator[int]:
    """A new pybullet physics client in DIRECT mode (no display), disconnected when the block ends."""
    client = p.connect(p.DIRECT)
    try:
        yield client
    finally:
        p.disconnect(physicsClientId=client)


def build_world(client: int, scene: SimScene) -> dict[str, int]:
    """Load ``scene`` into the pybullet ``client`` with gravity along -z; return {object id: body id}, the table
    first. Raise SimulationError naming two objects that overlap by more than OVERLAP_TOLERANCE at the start (the
    client then holds a broken world: disconnect it)."""
    check_type(scene, SimScene, "the simulation scene", SimulationError, " (sim.world.read_sim_scene reads one)")
    p.setGravity(0.0, 0.0, -GRAVITY, physicsClientId=client)
    p.setPhysicsEngineParameter(numSolverIterations=SOLVER_ITERATIONS, physicsClientId=client)
    bodies = {TABLE_ID: _table_body(client, scene.table)}
    for obj in scene.objects:
        bodies[obj.id] = _object_body(client, obj)
    check_overlaps(client, bodies)
    return bodies


def check_overlaps(client: int, bodies: dict[str, int]) -> None:
    """Raise SimulationError naming the most deeply interpenetrating pair of ``bodies`` ({id: body}) if any pair
    overlaps by more than OVERLAP_TOLERANCE metres: the physics would throw them apart."""
    overlaps = sorted((c.distance, c.a, c.b) for c in contacts(client, bodies, distance=0.0)
                      if c.distance < -OVERLAP_TOLERANCE)
    if overlaps:
        depth, a, b = overlaps[0]
        more = f" (and {len(overlaps) - 1} more pair{'s' * (len(overlaps) > 2)})" if len(overlaps) > 1 else ""
        raise SimulationError(f"objects {a!r} and {b!r} overlap by {-depth * 1000:.1f} mm at the start{more}: the "
                              "physics would throw them apart; move them apart or onto each other")


def settle(client: int, bodies: Iterable[int], max_steps: int = 2400) -> int:
    """Step the simulation until every body of ``bodies`` (body ids) moves slower than REST_SPEED and REST_SPIN, at
    most ``max_steps`` steps; return the number of steps taken."""
    bodies = list(bodies)
    steps = 0
    while steps < max_steps:
        for _ in range(min(CHECK_EVERY, max_steps - steps)):
            p.stepSimulation(physicsClientId=client)
            steps += 1
        if all(_at_rest(client, body) for body in bodies):
            break
    return steps


def _at_rest(client: int, body: int) -> bool:
    linear, angular = p.getBaseVelocity(body, physicsClientId=client)
    return max(map(abs, linear)) < REST_SPEED and max(map(abs, angular)) < REST_SPIN


def _table_body(client: int, table: Table) -> int:
    """The table: a fixed box whose top face is z = 0."""
    half = [s / 2 for s in table.size]
    collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[*table.colour, 1.0],
                                 physicsClientId=client)
    body = p.createMultiBody(0.0, collision, visual, [*table.centre, -half[2]], physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=table.friction, physicsClientId=client)
    return body


def _object_body(client: int, obj: SimObject) -> int:
    """The body of one object: its shapes, mass (none if fixed), friction, rolling friction if it is round."""
    collision, visual = _shapes(client, obj)
    body = p.createMultiBody(0.0 if obj.fixed else obj.mass, collision, visual, obj.pose.position,
                             obj.pose.orientation, physicsClientId=client)
    round_thing = obj.shape in ("sphere", "cylinder")
    p.changeDynamics(body, -1, lateralFriction=obj.friction,
                     rollingFriction=ROLLING_FRICTION if round_thing else 0.0,
                     spinningFriction=SPINNING_FRICTION if round_thing else 0.0, physicsClientId=client)
    if obj.shape == "mesh":  # Bullet grows a mesh's convex hull by a 1 mm margin; without it the surface is the file's
        p.changeDynamics(body, -1, collisionMargin=0.0, physicsClientId=client)
    return body


def _shapes(client: int, obj: SimObject) -> tuple[int, int]:
    """The collision and visual shape ids of ``obj``; round things are drawn with the fine meshes of sphere_mesh and
    cylinder_mesh (pybullet's own are coarse: spheres 2 mm too small at 4 cm radius, cylinders 2 mm too high).
    SimulationError if pybullet cannot read the object's mesh file."""
    colour = [*obj.colour, 1.0]
    if obj.shape == "box":
        half = [s / 2 for s in obj.size]
        return (p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client),
                p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=colour, physicsClientId=client))
    if obj.shape in ("sphere", "cylinder"):
        radius = obj.size[0] / 2
        if obj.shape == "sphere":
            collision = p.createCollisionShape(p.GEOM_SPHERE, radius=radius, physicsClientId=client)
            vertices, indices, normals = sphere_mesh(radius)
        else:
            collision = p.createCollisionShape(p.GEOM_CYLINDER, radius=radius, height=obj.size[1],
                                               physicsClientId=client)
            vertices, indices, normals = cylinder_mesh(radius, obj.size[1])
        return collision, p.createVisualShape(p.GEOM_MESH, vertices=vertices.tolist(), indices=indices.tolist(),
                                              normals=normals.tolist(), rgbaColor=colour, physicsClientId=client)
    try:
        return (p.createCollisionShape(p.GEOM_MESH, fileName=obj.mesh, meshScale=obj.size, physicsClientId=client),
                p.createVisualShape(p.GEOM_MESH, fileName=obj.mesh, meshScale=obj.size, rgbaColor=colour,
                                    physicsClientId=client))
    except p.error:
        raise SimulationError(f"object {obj.id!r}: pybullet cannot read the mesh file {shown(obj.mesh)}") from None


def sphere_mesh(radius: float, segments: int = VISUAL_SEGMENTS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices (n, 3) on a sphere of ``radius`` metres about the origin, triangle indices (3 per triangle,
    counter-clockwise seen from outside) and unit normals: ``segments`` around, half as many from pole to pole."""
    latitude = np.linspace(0.0, np.pi, segments // 2 + 1)
    longitude = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    t, f = np.meshgrid(latitude, longitude, indexing="ij")
    normals = np.stack([np.sin(t) * np.cos(f), np.sin(t) * np.sin(f), np.cos(t)], axis=-1).reshape(-1, 3)
    ring = np.arange(segments)
    rows = np.arange(segments // 2)[:, None] * segments
    a, b = rows + ring, rows + (ring + 1) % segments
    quads = np.stack([a, a + segments, b, b, a + segments, b + segments], axis=-1)
    return normals * radius, quads.reshape(-1), normals


def cylinder_mesh(radius: float, height: float, segments: int = VISUAL_SEGMENTS
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices, triangle indices (counter-clockwise seen from outside) and unit normals of a closed cylinder of
    ``radius`` and ``height`` metres about the origin, its axis along z, ``segments`` around."""
    angle = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    rim = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(segments)])
    low, high = rim - [0, 0, height / 2], rim + [0, 0, height / 2]
    side = np.column_stack([np.cos(angle), np.sin(angle), np.zeros(segments)])
    centres = np.array([[0.0, 0.0, -height / 2], [0.0, 0.0, height / 2]])
    vertices = np.vstack([low, high, low, high, centres])  # side rings, cap rings (own normals), cap centres
    normals = np.vstack([side, side, np.tile([0.0, 0.0, -1.0], (segments, 1)), np.tile([0.0, 0.0, 1.0], (segments, 1)),
                         [[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]]])
    i, j = np.arange(segments), (np.arange(segments) + 1) % segments
    n, bottom, top = segments, 4 * segments, 4 * segments + 1
    triangles = np.vstack([np.column_stack([i, j, n + j]), np.column_stack([i, n + j, n + i]),
                           np.column_stack([np.full(n, bottom), 2 * n + j, 2 * n + i]),
                           np.column_stack([np.full(n, top), 3 * n + i, 3 * n + j])])
    return vertices, triangles.reshape(-1), normals
