"""Scenes: objects, who touches whom and who rests on what, read from JSON or Turtle, checked, and asserted
as OWL individuals in an RDF graph.

JSON form::

    {"name": "scene 1", "objects": [{"id": "cup", "label": "cup", "on": "table"}, {"id": "table"}],
     "touching": [["cup", "box"]]}

``on`` names the object's support and implies touching it. Optional fields: ``comment`` (scene and object),
``hand`` (object: true marks the robot's hand) and ``clouds`` (scene: a labelled ``.npz`` cloud, path relative
to the scene file, whose names are object ids). Any other field is an error. A scene without a hand gets the
robot's hand as an object ``hand`` that touches nothing.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

import networkx as nx
from rdflib import Graph, Literal, Namespace, URIRef
from rdflib.namespace import RDF, RDFS

from . import queries
from .errors import SceneError
from .vocabulary import AFF

HAND_ID = "hand"
ID_PATTERN = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]*\Z")
SCENE_FIELDS = {"name", "objects", "touching", "comment", "clouds"}
OBJECT_FIELDS = {"id", "label", "on", "hand", "comment"}
ADDED_HAND_COMMENT = "added by the reasoner: the scene names no hand"


@dataclass(frozen=True)
class SceneObject:
    """One object of a scene: its id, an optional label, the id of the object it rests on, whether it is the hand."""

    id: str
    label: str | None = None
    on: str | None = None
    hand: bool = False
    comment: str | None = None


@dataclass(frozen=True)
class Scene:
    """A checked scene: its objects (the hand among them) and every touching pair, support pairs included."""

    name: str
    objects: tuple[SceneObject, ...]
    touching: frozenset[tuple[str, str]]
    comment: str | None = None
    clouds: str | None = None
    _by_id: dict = field(default=None, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_by_id", {obj.id: obj for obj in self.objects})

    @property
    def ids(self) -> tuple[str, ...]:
        """The object ids in the order of the scene file."""
        return tuple(self._by_id)

    def object(self, object_id: str) -> SceneObject:
        """The object with this id; raise KeyError if there is none."""
        return self._by_id[object_id]

    @property
    def hand(self) -> str:
        """The id of the hand object."""
        return next(obj.id for obj in self.objects if obj.hand)


def make_scene(name: str, objects, touching=(), comment: str | None = None, clouds: str | None = None,
               source: str = "scene") -> Scene:
    """Check objects and touching pairs, add the robot's hand if none is given, and return the Scene."""
    objects = list(objects)
    ids = [obj.id for obj in objects]
    for obj in objects:
        if not isinstance(obj.id, str) or not ID_PATTERN.match(obj.id):
            raise SceneError(f"{source}: object id {obj.id!r} is not valid (use letters, digits, '_', '-', '.', "
                             "starting with a letter or '_')")
    duplicates = sorted({i for i in ids if ids.count(i) > 1})
    if duplicates:
        raise SceneError(f"{source}: object id {duplicates[0]!r} is given twice")
    hands = [obj.id for obj in objects if obj.hand]
    if len(hands) > 1:
        raise SceneError(f"{source}: a scene has one hand, but {', '.join(hands)} are all marked as hand")
    if len(objects) == len(hands):
        raise SceneError(f"{source}: the scene has no object besides the hand")
    if not hands and HAND_ID in ids:
        raise SceneError(f"{source}: object id {HAND_ID!r} is kept for the robot's hand: mark that object "
                         '"hand": true or rename it')
    known = set(ids)  # the robot's hand, added below when the scene names none, is no object to refer to
    for obj in objects:
        if obj.on is None:
            continue
        if obj.on not in known:
            raise SceneError(f"{source}: object {obj.id!r} rests on {obj.on!r}, which is not an object of the scene")
        if obj.on == obj.id:
            raise SceneError(f"{source}: object {obj.id!r} rests on itself")
        if obj.hand:
            raise SceneError(f"{source}: the hand {obj.id!r} cannot rest on an object")
        if obj.on in hands:
            raise SceneError(f"{source}: object {obj.id!r} rests on the hand {obj.on!r}; the hand supports nothing")
    supports = nx.DiGraph((obj.id, obj.on) for obj in objects if obj.on is not None)
    try:
        cycle = nx.find_cycle(supports)
    except nx.NetworkXNoCycle:
        cycle = None
    if cycle:
        chain = " -> ".join([edge[0] for edge in cycle] + [cycle[0][0]])
        raise SceneError(f"{source}: the supports form a cycle: {chain}")
    pairs = set()
    for pair in touching:
        if not isinstance(pair, (list, tuple)) or len(pair) != 2 or not all(isinstance(p, str) for p in pair):
            raise SceneError(f"{source}: a touching pair must be two object ids, got {pair!r}")
        a, b = pair
        for end in (a, b):
            if end not in known:
                raise SceneError(f"{source}: touching pair [{a!r}, {b!r}] names {end!r}, which is not an object "
                                 "of the scene")
        if a == b:
            raise SceneError(f"{source}: touching pair [{a!r}, {b!r}] pairs an object with itself")
        pairs.add(tuple(sorted((a, b))))
    pairs |= {tuple(sorted((obj.id, obj.on))) for obj in objects if obj.on is not None}
    if not hands:
        objects.append(SceneObject(HAND_ID, "robot hand", hand=True, comment=ADDED_HAND_COMMENT))
    return Scene(name, tuple(objects), frozenset(pairs), comment, clouds)


def read_scene(path: str | Path) -> Scene:
    """Read a scene from a ``.json`` or Turtle (``.ttl``) file; raise SceneError naming what is wrong."""
    path = Path(path)
    if not path.exists():
        raise SceneError(f"{path}: no such scene file")
    if not path.is_file():
        raise SceneError(f"{path}: not a file")
    if path.suffix.lower() in (".ttl", ".turtle"):
        graph = Graph()
        try:
            graph.parse(path, format="turtle")
        except Exception as error:  # rdflib's Turtle parser raises several unrelated exception types
            raise SceneError(f"{path}: not valid Turtle ({str(error).strip().splitlines()[0]})") from None
        return scene_from_graph(graph, str(path), default_name=path.stem)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as error:
        raise SceneError(f"{path}: not valid JSON ({error})") from None
    except OSError as error:
        raise SceneError(f"{path}: cannot be read ({error.strerror})") from None
    scene = scene_from_dict(data, str(path), default_name=path.stem)
    if scene.clouds is not None:
        clouds = (path.parent / scene.clouds).resolve()
        if not clouds.is_file():
            raise SceneError(f"{path}: the clouds file {scene.clouds!r} does not exist")
        scene = Scene(scene.name, scene.objects, scene.touching, scene.comment, str(clouds))
    return scene


def scene_from_dict(data, source: str = "scene", default_name: str = "scene") -> Scene:
    """Build a Scene from the JSON form (already parsed), checking every field."""
    if not isinstance(data, dict):
        raise SceneError(f"{source}: a scene must be a JSON object")
    _check_fields(data, SCENE_FIELDS, f"{source}: the scene", "a scene")
    objects = data.get("objects")
    if not isinstance(objects, list) or not objects:
        raise SceneError(f"{source}: 'objects' must be a non-empty list")
    built = []
    for index, item in enumerate(objects):
        if not isinstance(item, dict):
            raise SceneError(f"{source}: object {index + 1} is not a JSON object")
        name = item.get("id", f"number {index + 1}")
        _check_fields(item, OBJECT_FIELDS, f"{source}: object {name!r}", "an object")
        if "id" not in item:
            raise SceneError(f"{source}: object {index + 1} has no 'id'")
        for key in ("label", "on", "comment"):
            if key in item and not isinstance(item[key], str):
                raise SceneError(f"{source}: object {name!r}: {key!r} must be a string")
        if "hand" in item and not isinstance(item["hand"], bool):
            raise SceneError(f"{source}: object {name!r}: 'hand' must be true or false")
        built.append(SceneObject(item["id"], item.get("label"), item.get("on"), item.get("hand", False),
                                 item.get("comment")))
    touching = data.get("touching", [])
    if not isinstance(touching, list):
        raise SceneError(f"{source}: 'touching' must be a list of pairs")
    for key in ("name", "comment", "clouds"):
        if key in data and not isinstance(data[key], str):
            raise SceneError(f"{source}: {key!r} must be a string")
    return make_scene(data.get("name", default_name), built, touching, data.get("comment"), data.get("clouds"),
                      source)


def _check_fields(item: dict, allowed: set[str], where: str, kind: str) -> None:
    unknown = sorted(set(item) - allowed)
    if unknown:
        raise SceneError(f"{where} has field {unknown[0]!r}, which the scene format does not define for {kind} "
                         f"(fields: {', '.join(sorted(allowed))})")


def scene_to_dict(scene: Scene) -> dict:
    """The JSON form of a scene (the reasoner's added hand left out)."""
    objects = []
    for obj in scene.objects:
        if obj.hand and obj.id == HAND_ID and obj.comment == ADDED_HAND_COMMENT:
            continue
        item = {"id": obj.id}
        for key in ("label", "on", "comment"):
            if getattr(obj, key) is not None:
                item[key] = getattr(obj, key)
        if obj.hand:
            item["hand"] = True
        objects.append(item)
    supports = {tuple(sorted((obj.id, obj.on))) for obj in scene.objects if obj.on}
    data = {"name": scene.name, "objects": objects,
            "touching": [list(pair) for pair in sorted(scene.touching - supports)]}
    if scene.comment:
        data["comment"] = scene.comment
    if scene.clouds:
        data["clouds"] = scene.clouds
    return data


# ---------------------------------------------------------------- RDF

def scene_node(scene_name: str) -> URIRef:
    """The IRI of the scene itself: ``urn:affordances:scene:<name>``."""
    return URIRef(f"urn:affordances:scene:{quote(scene_name, safe='')}")


def scene_namespace(scene_name: str) -> Namespace:
    """The namespace of a scene's objects, ``<scene IRI>#<object id>``; inferred affordances use
    ``#affordance/...``, which no object id can spell (ids have no '/')."""
    return Namespace(f"{scene_node(scene_name)}#")


def scene_to_graph(scene: Scene) -> Graph:
    """Assert a scene as OWL individuals: an aff:Scene, its aff:SceneObject (aff:Hand) members, aff:restsOn and
    aff:touches (written in both directions, since rdflib does no OWL reasoning)."""
    ns = scene_namespace(scene.name)
    graph = Graph()
    graph.bind("aff", AFF)
    graph.bind("scene", ns)
    scene_iri = scene_node(scene.name)
    graph.add((scene_iri, RDF.type, AFF.Scene))
    graph.add((scene_iri, AFF.sceneName, Literal(scene.name)))
    if scene.comment:
        graph.add((scene_iri, RDFS.comment, Literal(scene.comment)))
    for obj in scene.objects:
        node = ns[obj.id]
        graph.add((node, RDF.type, AFF.Hand if obj.hand else AFF.SceneObject))
        graph.add((node, AFF.objectId, Literal(obj.id)))
        graph.add((node, AFF.inScene, scene_iri))
        if obj.label is not None:
            graph.add((node, RDFS.label, Literal(obj.label)))
        if obj.comment is not None:
            graph.add((node, RDFS.comment, Literal(obj.comment)))
        if obj.on is not None:
            graph.add((node, AFF.restsOn, ns[obj.on]))
    for a, b in scene.touching:
        graph.add((ns[a], AFF.touches, ns[b]))
        graph.add((ns[b], AFF.touches, ns[a]))
    return graph


TURTLE_OBJECT_PREDICATES = {RDF.type, RDFS.label, RDFS.comment, AFF.objectId, AFF.restsOn, AFF.touches,
                            AFF.inScene}
TURTLE_SCENE_PREDICATES = {RDF.type, RDFS.label, RDFS.comment, AFF.sceneName}


def scene_from_graph(graph: Graph, source: str = "scene", default_name: str = "scene") -> Scene:
    """Read a scene asserted in RDF (the Turtle form): aff:SceneObject / aff:Hand individuals with aff:objectId
    (or the IRI's last part as id), aff:restsOn, aff:touches; at most one aff:Scene with aff:sceneName."""
    scenes = set(graph.subjects(RDF.type, AFF.Scene))
    if len(scenes) > 1:
        raise SceneError(f"{source}: the file describes {len(scenes)} scenes; give one per file")
    name = default_name
    for node in scenes:
        _check_predicates(graph, node, TURTLE_SCENE_PREDICATES, source, "the scene")
        name = str(graph.value(node, AFF.sceneName) or graph.value(node, RDFS.label) or default_name)
    rows = queries.run("scene_objects", graph)
    if not rows:
        raise SceneError(f"{source}: the file has no aff:SceneObject")
    typed = {row.object for row in rows}
    for predicate in (AFF.objectId, AFF.restsOn, AFF.touches, AFF.inScene):
        for subject in graph.subjects(predicate, None):
            if subject not in typed:
                raise SceneError(f"{source}: {_iri_tail(subject)!r} has aff:{_iri_tail(predicate)} but is not typed "
                                 "aff:SceneObject or aff:Hand")
    for node in typed:
        if not isinstance(node, URIRef):
            raise SceneError(f"{source}: a scene object is a blank node; give each object an IRI")
    ids: dict[URIRef, str] = {}
    for row in rows:
        ids[row.object] = str(row.id) if row.id is not None else _iri_tail(row.object)
    objects = {}
    for row in rows:
        _check_predicates(graph, row.object, TURTLE_OBJECT_PREDICATES, source, f"object {ids[row.object]!r}")
        supports = set(graph.objects(row.object, AFF.restsOn))
        if len(supports) > 1:
            raise SceneError(f"{source}: object {ids[row.object]!r} rests on {len(supports)} objects; give one")
        support = next(iter(supports), None)
        if support is not None and support not in ids:
            raise SceneError(f"{source}: object {ids[row.object]!r} rests on {_iri_tail(support)!r}, which is not an "
                             "aff:SceneObject")
        objects[row.object] = SceneObject(ids[row.object], _text(row.label), ids.get(support),
                                          bool(row.hand), _text(row.comment))
    touching = []
    for a, b in graph.subject_objects(AFF.touches):
        for end in (a, b):
            if end not in ids:
                raise SceneError(f"{source}: a touching pair names {_iri_tail(end)!r}, which is not an "
                                 "aff:SceneObject")
        touching.append((ids[a], ids[b]))
    return make_scene(name, list(objects.values()), touching, None, None, source)


def _check_predicates(graph: Graph, node, allowed: set, source: str, where: str) -> None:
    for predicate in sorted(set(graph.predicates(node)) - allowed):
        raise SceneError(f"{source}: {where} has property <{predicate}>, which the scene format does not define")


def _iri_tail(node) -> str:
    return re.split(r"[#/:]", str(node))[-1]


def _text(value) -> str | None:
    return None if value is None else str(value)
