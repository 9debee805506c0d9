"""Scenes: objects, who touches whom and who rests on what, read from JSON or Turtle, checked, and asserted
as OWL individuals in an RDF graph.

JSON form::

    {"name": "scene 1", "objects": [{"id": "cup", "label": "cup", "on": "table"}, {"id": "table"}],
     "touching": [["cup", "box"]]}

``on`` names the object's support and implies touching it. Optional fields: ``comment`` (scene and object),
``hand`` (object: true marks the robot's hand), ``clouds`` (scene: a labelled ``.npz`` cloud, path relative
to the scene file, whose names are object ids), and the object knowledge of docs/knowledge.md: ``category`` (a
category name or a list of them) and ``facts`` (``[relation, id]``, ``[relation, {"some": category}]``, each
possibly after ``"not"``), checked against the ontology when an analysis reads them (reasoner.object_knowledge).
Any other field is an error. A scene without a hand gets the robot's hand as an object ``hand`` that touches
nothing.
"""

from __future__ import annotations

import re
import reprlib
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from urllib.parse import quote

from rdflib import BNode, Graph, Literal, Namespace, URIRef
from rdflib.namespace import OWL, RDF, RDFS, XSD

from . import queries
from .engine import RDFLIB_TERMS, Terms
from .errors import SceneError
from .inputs import input_file, quiet_rdflib, read_json, shown
from .rdfxml import ordered_graph, read_rdfxml
from .vocabulary import AFF, NAME_PATTERN, NAME_RULE

HAND_ID = "hand"
# What a scene's text cannot hold: lone surrogates (no Unicode), and the control characters XML 1.0 cannot hold
# (all but tab and line breaks); a name, which is one line, holds only printable characters (str.isprintable: no
# control character, no line or paragraph separator such as U+2028, no format character).
NOT_TEXT = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")
NOT_NAME = re.compile("[\x00-\x1f\x7f-\x9f\ud800-\udfff\ufffe\uffff]")  # named first; then str.isprintable
SCENE_FIELDS = {"name", "objects", "touching", "comment", "clouds"}
OBJECT_FIELDS = {"id", "label", "on", "hand", "comment", "category", "facts"}
#: Most categories and facts one object may state.
MAX_KNOWLEDGE = 64
ADDED_HAND_COMMENT = "added by the reasoner: the scene names no hand"


@dataclass(frozen=True)
class Fact:
    """A fact of object knowledge about a scene object: it has the object ``relation`` (a local name, ``contains``)
    to the scene object ``target``, or, with ``some``, to some object of the category named ``target``; ``negated``:
    it has not."""

    relation: str
    target: str
    some: bool = False
    negated: bool = False


@dataclass(frozen=True)
class SceneObject:
    """One object of a scene: its id, an optional label, the id of the object it rests on, whether it is the hand,
    and the object knowledge stated about it: category names and facts."""

    id: str
    label: str | None = None
    on: str | None = None
    hand: bool = False
    comment: str | None = None
    categories: tuple[str, ...] = ()
    facts: tuple[Fact, ...] = ()


@dataclass(frozen=True)
class Scene:
    """A checked scene: its objects (the hand among them) and every touching pair, support pairs included."""

    name: str
    objects: tuple[SceneObject, ...]
    touching: frozenset[tuple[str, str]]
    comment: str | None = None
    clouds: str | None = None
    _by_id: dict = field(default=None, repr=False, compare=False, hash=False)
    # computed once, so that the caches keyed by scenes (their hash) and id look-ups cost no more for a large scene
    _ids: tuple = field(default=None, init=False, repr=False, compare=False, hash=False)
    _hand: str | None = field(default=None, init=False, repr=False, compare=False, hash=False)
    _hash: int | None = field(default=None, init=False, repr=False, compare=False, hash=False)
    # set by make_scene, whose checks a Scene(...) built directly (or dataclasses.replace) skips
    _checked: bool = field(default=False, init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_by_id", {obj.id: obj for obj in self.objects})
        object.__setattr__(self, "_ids", tuple(self._by_id))

    def __hash__(self) -> int:
        """The hash of the scene's value, computed once (a Scene is immutable)."""
        if self._hash is None:
            object.__setattr__(self, "_hash", hash((self.name, self.objects, self.touching, self.comment,
                                                    self.clouds)))
        return self._hash

    @property
    def ids(self) -> tuple[str, ...]:
        """The object ids in the order of the scene file."""
        return self._ids

    def has_object(self, object_id: str) -> bool:
        """Whether the scene has an object with this id."""
        return object_id in self._by_id

    def object(self, object_id: str) -> SceneObject:
        """The object with this id; raise KeyError if there is none."""
        return self._by_id[object_id]

    @property
    def hand(self) -> str:
        """The id of the hand object; SceneError for a Scene built without one (make_scene adds it)."""
        found = self._hand
        if found is None:
            found = next((obj.id for obj in self.objects if getattr(obj, "hand", False) is True), None)
            if found is None:
                raise SceneError(f"scene {shown(self.name)!r} has no hand; build scenes with "
                                 "reasoner.scene.make_scene, which adds the robot's hand")
            object.__setattr__(self, "_hand", found)
        return found


def make_scene(name: str, objects, touching=(), comment: str | None = None, clouds: str | None = None,
               source: str = "scene") -> Scene:
    """Check objects (SceneObject values) and touching pairs (two ids each), add the robot's hand if none is given,
    and return the Scene; raise SceneError naming what is wrong."""
    _check_text(name, "'name'", source, NOT_NAME)
    if comment is not None:
        _check_text(comment, "'comment'", source)
    if clouds is not None and not isinstance(clouds, str):
        raise SceneError(f"{source}: 'clouds' must be a string")
    objects = _as_list(objects, "the objects", source)
    for obj in objects:
        _check_object(obj, source)
    ids = [obj.id for obj in objects]
    duplicates = sorted(i for i, count in Counter(ids).items() if count > 1)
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
    for obj in objects:
        for fact in obj.facts:
            if not fact.some and fact.target not in known:
                raise SceneError(f"{source}: object {obj.id!r}: fact {_fact_text(fact)} names {fact.target!r}, "
                                 "which is not an object of the scene")
            if not fact.some and fact.target == obj.id:
                raise SceneError(f"{source}: object {obj.id!r}: fact {_fact_text(fact)} is about the object "
                                 "itself")
    cycle = _support_cycle(objects)
    if cycle:
        raise SceneError(f"{source}: the supports form a cycle: {' -> '.join(cycle + [cycle[0]])}")
    pairs = set()
    for pair in _as_list(touching, "'touching'", source):
        if not isinstance(pair, (list, tuple)) or len(pair) != 2 or not all(isinstance(p, str) for p in pair):
            raise SceneError(f"{source}: a touching pair must be two object ids, got {reprlib.repr(pair)}")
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
    scene = Scene(name, tuple(objects), frozenset(pairs), comment, clouds)
    object.__setattr__(scene, "_checked", True)
    return scene


def _as_list(value, what: str, source: str) -> list:
    """``value``, an iterable that is no string or mapping, as a list; raise SceneError otherwise."""
    if isinstance(value, (str, bytes, dict)) or not isinstance(value, Iterable):
        raise SceneError(f"{source}: {what} must be a list, got {type(value).__name__}")
    return list(value)


def _check_object(obj, source: str) -> None:
    """Raise SceneError unless ``obj`` is a SceneObject with a valid id, text label and comment, an id or None as
    support, and true or false as hand."""
    if not isinstance(obj, SceneObject):
        raise SceneError(f"{source}: a scene object must be a SceneObject, got {type(obj).__name__}")
    if not isinstance(obj.id, str) or not NAME_PATTERN.match(obj.id):
        raise SceneError(f"{source}: object id {reprlib.repr(obj.id)} is not valid ({NAME_RULE})")
    for key in ("label", "comment"):
        if getattr(obj, key) is not None:
            _check_text(getattr(obj, key), f"object {obj.id!r}: {key!r}", source)
    if obj.on is not None and not isinstance(obj.on, str):
        raise SceneError(f"{source}: object {obj.id!r}: 'on' must be a string")
    if not isinstance(obj.hand, bool):
        raise SceneError(f"{source}: object {obj.id!r}: 'hand' must be true or false")
    if not isinstance(obj.categories, tuple) or not isinstance(obj.facts, tuple):
        raise SceneError(f"{source}: object {obj.id!r}: categories and facts must be tuples")
    if len(obj.categories) + len(obj.facts) > MAX_KNOWLEDGE:
        raise SceneError(f"{source}: object {obj.id!r} states more than {MAX_KNOWLEDGE} categories and facts")
    for name in obj.categories:
        _check_text(name, f"object {obj.id!r}: a category", source, NOT_NAME)
    for fact in obj.facts:
        if not (isinstance(fact, Fact) and isinstance(fact.relation, str) and isinstance(fact.target, str)
                and isinstance(fact.some, bool) and isinstance(fact.negated, bool)):
            raise SceneError(f"{source}: object {obj.id!r}: a fact must be a Fact of a relation and a target")
        _check_text(fact.relation, f"object {obj.id!r}: a fact's relation", source, NOT_NAME)
        _check_text(fact.target, f"object {obj.id!r}: a fact's target", source, NOT_NAME)


def facts_to_json(facts) -> list:
    """Facts in the JSON form of a scene object's ``facts``."""
    return [(["not"] if fact.negated else []) + [fact.relation, {"some": fact.target} if fact.some else fact.target]
            for fact in facts]


def _fact_text(fact: Fact) -> str:
    """A fact as the JSON form writes it, for messages."""
    target = f'{{"some": {fact.target!r}}}' if fact.some else repr(fact.target)
    return f"[{'not, ' if fact.negated else ''}{fact.relation!r}, {target}]"


def categories_from_json(value, where: str) -> tuple[str, ...]:
    """The ``category`` field of a scene object: one name or a list of names; SceneError naming ``where``."""
    names = [value] if isinstance(value, str) else value
    if not isinstance(names, list) or not all(isinstance(name, str) for name in names):
        raise SceneError(f"{where}: 'category' must be a category name or a list of them")
    if len(names) > MAX_KNOWLEDGE:
        raise SceneError(f"{where}: more than {MAX_KNOWLEDGE} categories")
    return tuple(names)


def facts_from_json(value, where: str) -> tuple[Fact, ...]:
    """The ``facts`` field of a scene object: a list of [relation, id], [relation, {"some": category}], each possibly
    after "not"; SceneError naming ``where``."""
    if not isinstance(value, list):
        raise SceneError(f"{where}: 'facts' must be a list of facts")
    if len(value) > MAX_KNOWLEDGE:
        raise SceneError(f"{where}: more than {MAX_KNOWLEDGE} facts")
    facts = []
    for item in value:
        negated = isinstance(item, list) and len(item) == 3 and item[0] == "not"
        parts = item[1:] if negated else item
        if not (isinstance(parts, list) and len(parts) == 2 and isinstance(parts[0], str)
                and (isinstance(parts[1], str) or (isinstance(parts[1], dict) and set(parts[1]) == {"some"}
                                                   and isinstance(parts[1]["some"], str)))):
            raise SceneError(f'{where}: fact {reprlib.repr(item)} is none of [relation, id], [relation, {{"some": '
                             'category}], ["not", relation, id], ["not", relation, {"some": category}]')
        relation, target = parts
        some = isinstance(target, dict)
        facts.append(Fact(relation, target["some"] if some else target, some, negated))
    return tuple(facts)


def _check_text(text, what: str, source: str, forbidden: re.Pattern = NOT_TEXT) -> None:
    """Raise SceneError unless ``text`` is a string free of the ``forbidden`` characters (NOT_TEXT or NOT_NAME),
    which RDF/XML, Unicode or a one-line name cannot hold."""
    if not isinstance(text, str):
        raise SceneError(f"{source}: {what} must be a string")
    found = forbidden.search(text)
    if found is None and forbidden is NOT_NAME:
        found = next((m for m in re.finditer(".", text, re.S) if not m.group().isprintable()), None)
    if found is None:
        return
    char = found.group()
    if "\ud800" <= char <= "\udfff":
        raise SceneError(f"{source}: {what} holds {char!r}, a lone surrogate, which is not valid Unicode")
    if forbidden is NOT_NAME:
        raise SceneError(f"{source}: {what} holds the character {char!r}; a name is one line of printable text")
    raise SceneError(f"{source}: {what} holds the character {char!r}, which XML cannot hold")


def _support_cycle(objects) -> list[str] | None:
    """The ids along a cycle of supports, or None. Each object rests on at most one, so a walk up the supports from
    each object, stopped at an object walked from before, visits every object once (networkx's find_cycle, used
    before, took 19 s on a tower 2,000 objects high)."""
    support = {obj.id: obj.on for obj in objects if obj.on is not None}
    done: set[str] = set()
    for start in support:
        walk: dict[str, int] = {}  # id -> its position on this walk
        node = start
        while node in support and node not in done and node not in walk:
            walk[node] = len(walk)
            node = support[node]
        if node in walk:
            return list(walk)[walk[node]:]
        done.update(walk)
    return None


def read_scene(path: str | Path) -> Scene:
    """Read a scene from a ``.json`` or Turtle (``.ttl``) file; raise SceneError naming what is wrong."""
    path = input_file(path, "scene file", SceneError)
    if path.suffix.lower() in (".ttl", ".turtle"):
        return scene_from_graph(read_rdf_file(path), str(path), default_name=path.stem)
    scene = scene_from_dict(read_json(path, "valid JSON", SceneError), str(path), default_name=path.stem)
    if scene.clouds is not None:
        clouds = input_file(path.parent / scene.clouds, "clouds file", SceneError).resolve()
        scene = Scene(scene.name, scene.objects, scene.touching, scene.comment, str(clouds))
    return scene


#: The RDF syntaxes read_rdf_file reads (rdflib's format names) and their names in messages.
RDF_SYNTAX_NAMES = {"turtle": "Turtle", "nt": "N-Triples", "xml": "RDF/XML"}


def read_rdf_file(path: Path, syntax: str = "turtle") -> Graph:
    """The graph of the RDF file at ``path`` in ``syntax`` (a key of RDF_SYNTAX_NAMES; RDF/XML with
    reasoner.rdfxml's limits); SceneError naming the file and the parser's reason when it is not valid."""
    try:
        with quiet_rdflib():
            if syntax == "xml":
                return read_rdfxml(path, SceneError)
            graph = Graph()
            graph.parse(path, format=syntax)
            return graph
    except SceneError:
        raise
    except Exception as error:  # rdflib's parsers raise several unrelated exception types
        raise SceneError(f"{shown(path)}: not valid {RDF_SYNTAX_NAMES[syntax]} ({turtle_reason(error)})") from None


def turtle_reason(error: Exception) -> str:
    """rdflib's reason for rejecting a Turtle file, on one line: where, and what it expected (the quoted text that
    follows it left out)."""
    text = " ".join(str(error).split(" in:")[0].split())
    return shown(text) if text else type(error).__name__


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
        _check_fields(item, OBJECT_FIELDS, f"{source}: object {reprlib.repr(name)}", "an object")
        if "id" not in item:
            raise SceneError(f"{source}: object {index + 1} has no 'id'")
        for key in ("label", "on", "comment"):  # JSON's null is no value of these fields
            if key in item and not isinstance(item[key], str):
                raise SceneError(f"{source}: object {reprlib.repr(name)}: {key!r} must be a string")
        where = f"{source}: object {reprlib.repr(name)}"
        built.append(SceneObject(item["id"], item.get("label"), item.get("on"), item.get("hand", False),
                                 item.get("comment"),
                                 categories_from_json(item["category"], where) if "category" in item else (),
                                 facts_from_json(item["facts"], where) if "facts" in item else ()))
    for key in ("name", "comment", "clouds"):
        if key in data and not isinstance(data[key], str):
            raise SceneError(f"{source}: {key!r} must be a string")
    return make_scene(data.get("name", default_name), built, data.get("touching", []), data.get("comment"),
                      data.get("clouds"), source)


def _check_fields(item: dict, allowed: set[str], where: str, kind: str) -> None:
    unknown = sorted(set(item) - allowed, key=str)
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
        if obj.categories:
            item["category"] = list(obj.categories)
        if obj.facts:
            item["facts"] = facts_to_json(obj.facts)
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
    """Assert a scene as OWL individuals (see :func:`scene_statements`) in an rdflib graph."""
    graph = ordered_graph()  # the same document on every run
    graph.bind("aff", AFF)
    graph.bind("scene", scene_namespace(scene.name))
    for triple in scene_statements(scene):
        graph.add(triple)
    return graph


def scene_statements(scene: Scene, terms: Terms = RDFLIB_TERMS) -> Iterator[tuple]:
    """The triples asserting a scene as OWL individuals, made of ``terms`` (rdflib's by default): an aff:Scene, its
    aff:SceneObject (aff:Hand) members, aff:restsOn and aff:touches (written in both directions, since rdflib does no
    OWL reasoning), in the same order on every run."""
    ns, iri, text, aff = str(scene_namespace(scene.name)), terms.iri, terms.text, terms.aff
    a, label, comment = iri(str(RDF.type)), iri(str(RDFS.label)), iri(str(RDFS.comment))
    object_id, in_scene, rests_on, touches = aff("objectId"), aff("inScene"), aff("restsOn"), aff("touches")
    scene_iri = iri(str(scene_node(scene.name)))
    yield scene_iri, a, aff("Scene")
    yield scene_iri, aff("sceneName"), text(scene.name)
    if scene.comment:
        yield scene_iri, comment, text(scene.comment)
    node = {obj.id: iri(ns + obj.id) for obj in scene.objects}
    hand, scene_object = aff("Hand"), aff("SceneObject")
    for obj in scene.objects:
        subject = node[obj.id]
        yield subject, a, hand if obj.hand else scene_object
        yield subject, object_id, text(obj.id)
        yield subject, in_scene, scene_iri
        if obj.label is not None:
            yield subject, label, text(obj.label)
        if obj.comment is not None:
            yield subject, comment, text(obj.comment)
        if obj.on is not None:
            yield subject, rests_on, node[obj.on]
    for first, second in sorted(scene.touching):  # sorted: the graph's triples in the same order on every run
        yield node[first], touches, node[second]
        yield node[second], touches, node[first]


TURTLE_OBJECT_PREDICATES = {RDF.type, RDFS.label, RDFS.comment, AFF.objectId, AFF.restsOn, AFF.touches,
                            AFF.inScene}
TURTLE_SCENE_PREDICATES = {RDF.type, RDFS.label, RDFS.comment, AFF.sceneName}
#: Types of a scene object that say what it is in the scene, not its category.
SCENE_TYPES = {AFF.SceneObject, AFF.Hand, URIRef("http://www.w3.org/2002/07/owl#NamedIndividual")}


def scene_from_graph(graph: Graph, source: str = "scene", default_name: str = "scene") -> Scene:
    """Read a scene asserted in RDF (the Turtle form): aff:SceneObject / aff:Hand individuals with aff:objectId
    (or the IRI's last part as id), aff:restsOn, aff:touches; at most one aff:Scene with aff:sceneName. Object
    knowledge: another ``rdf:type`` in the ontology's namespace names a category (``a aff:Cup``), another property
    of that namespace towards a scene object a fact (``aff:contains <#water>``), and the other fact forms as OWL
    writes them (:func:`knowledge_from_graph`); the ontology checks all of it when an analysis reads them."""
    scenes = set(graph.subjects(RDF.type, AFF.Scene))
    if len(scenes) > 1:
        raise SceneError(f"{source}: the file describes {len(scenes)} scenes; give one per file")
    name = default_name
    for node in scenes:
        _check_predicates(graph, node, TURTLE_SCENE_PREDICATES, source, "the scene")
        name = (_text(_single(graph, node, AFF.sceneName, source, "the scene"), AFF.sceneName, source, "the scene")
                or _text(_single(graph, node, RDFS.label, source, "the scene"), RDFS.label, source, "the scene")
                or default_name)
    rows = queries.run("scene_objects", graph)
    if not rows:
        raise SceneError(f"{source}: the file has no aff:SceneObject")
    nodes = list(dict.fromkeys(row.object for row in rows))  # a row per value of each property: one per object
    typed, hands = set(nodes), {row.object for row in rows if bool(row.hand)}
    for predicate in (AFF.objectId, AFF.restsOn, AFF.touches, AFF.inScene):
        for subject in graph.subjects(predicate, None):
            if subject not in typed:
                raise SceneError(f"{source}: {iri_tail(subject)!r} has {_prefixed(predicate)} but is not typed "
                                 "aff:SceneObject or aff:Hand")
    for node in nodes:
        if not isinstance(node, URIRef):
            raise SceneError(f"{source}: a scene object is a blank node; give each object an IRI")
    ids: dict[URIRef, str] = {}
    for node in nodes:
        where = f"object {iri_tail(node)!r}"
        given = _text(_single(graph, node, AFF.objectId, source, where), AFF.objectId, source, where, language=False)
        ids[node] = given if given is not None else iri_tail(node)
    knowledge = knowledge_from_graph(graph, ids, source, TURTLE_OBJECT_PREDICATES)
    objects = []
    for node in nodes:
        where = f"object {ids[node]!r}"
        categories, facts = knowledge.get(ids[node], ((), ()))
        support = _single(graph, node, AFF.restsOn, source, where)
        if support is not None and support not in ids:
            raise SceneError(f"{source}: {where} rests on {iri_tail(support)!r}, which is not an aff:SceneObject")
        objects.append(SceneObject(
            ids[node], _text(_single(graph, node, RDFS.label, source, where), RDFS.label, source, where),
            ids.get(support), node in hands,
            _text(_single(graph, node, RDFS.comment, source, where), RDFS.comment, source, where), categories, facts))
    touching = []
    for a, b in graph.subject_objects(AFF.touches):
        for end in (a, b):
            if end not in ids:
                raise SceneError(f"{source}: a touching pair names {iri_tail(end)!r}, which is not an "
                                 "aff:SceneObject")
        touching.append((ids[a], ids[b]))
    return make_scene(name, objects, touching, None, None, source)


def knowledge_from_graph(graph: Graph, ids: dict, source: str, allowed: set) -> dict:
    """The object knowledge that ``graph`` states about the nodes of ``ids`` ({node: object id}), as {id:
    (categories, facts)}, in OWL's forms (docs/knowledge.md, "Turtle"): ``a aff:Cup``; ``aff:contains <#water>``;
    ``a [a owl:Restriction; owl:onProperty aff:contains; owl:someValuesFrom aff:Liquid]`` and its
    ``[owl:complementOf ...]``; ``[] a owl:NegativePropertyAssertion; owl:sourceIndividual ...;
    owl:assertionProperty ...; owl:targetIndividual ...``. Names are the IRIs' local names, checked against the
    ontology later; SceneError for a property of a node that is neither in ``allowed`` nor a fact, or a form the
    scene format does not read."""
    found: dict[str, tuple[list, list]] = {}
    for node, object_id in ids.items():
        where = f"object {object_id!r}"
        categories, facts = found.setdefault(object_id, ([], []))
        for predicate, value in sorted(graph.predicate_objects(node)):
            if predicate == RDF.type and isinstance(value, BNode):
                facts.append(_type_fact(graph, value, source, where))
            elif predicate == RDF.type:
                if value not in SCENE_TYPES and str(value).startswith(str(AFF)):
                    categories.append(iri_tail(value))
            elif predicate not in allowed and str(predicate).startswith(str(AFF)) and value in ids:
                facts.append(Fact(iri_tail(predicate), ids[value]))
            elif predicate not in allowed:
                raise SceneError(f"{source}: {where} has property <{predicate}>, which the scene format does not "
                                 "define")
    for assertion in sorted(graph.subjects(RDF.type, OWL.NegativePropertyAssertion)):
        where = "a negative property assertion"
        parts = [_single(graph, assertion, part, source, where)
                 for part in (OWL.sourceIndividual, OWL.assertionProperty, OWL.targetIndividual)]
        if parts[0] not in ids or parts[2] not in ids or not str(parts[1]).startswith(str(AFF)):
            raise SceneError(f"{source}: {where} needs an owl:sourceIndividual and an owl:targetIndividual that are "
                             "scene objects and an owl:assertionProperty of the ontology")
        found[ids[parts[0]]][1].append(Fact(iri_tail(parts[1]), ids[parts[2]], negated=True))
    return {object_id: (tuple(sorted(categories)), tuple(facts)) for object_id, (categories, facts) in found.items()
            if categories or facts}


def _type_fact(graph: Graph, node: BNode, source: str, where: str) -> Fact:
    """The "some" fact that a type expression states (a someValuesFrom restriction, or its complement)."""
    inner = graph.value(node, OWL.complementOf)
    restriction = node if inner is None else inner
    relation = graph.value(restriction, OWL.onProperty)
    category = graph.value(restriction, OWL.someValuesFrom)
    if (restriction, RDF.type, OWL.Restriction) not in graph or not all(
            isinstance(term, URIRef) and str(term).startswith(str(AFF)) for term in (relation, category)):
        raise SceneError(f"{source}: {where} has a type expression the scene format does not read (it reads "
                         "owl:someValuesFrom restrictions on the ontology's relations, and their owl:complementOf)")
    return Fact(iri_tail(relation), iri_tail(category), some=True, negated=inner is not None)


def _single(graph: Graph, node, predicate: URIRef, source: str, where: str):
    """The one value of a single-valued property of ``node``, or None; raise SceneError naming ``where`` and the
    property when it has several. A label or comment may be given in several languages: the one without a
    language tag is read, else the English one, else the first language in alphabetical order."""
    values = {_plain(value) for value in graph.objects(node, predicate)}
    if predicate in (RDFS.label, RDFS.comment) and len(values) > 1:
        values = _one_language(values)
    if len(values) > 1:
        listed = ", ".join(repr(iri_tail(v) if isinstance(v, URIRef) else shown(v)) for v in sorted(values))
        raise SceneError(f"{source}: {where} has {len(values)} values of {_prefixed(predicate)} ({listed}); give one")
    return next(iter(values)) if values else None


def _plain(value):
    """``value``, a literal typed xsd:string made the plain literal it is in RDF 1.1 ("cup" and "cup"^^xsd:string
    are one value)."""
    return Literal(str(value)) if isinstance(value, Literal) and value.datatype == XSD.string else value


def _one_language(texts: set) -> set:
    """Of ``texts`` (literals), those without a language tag, else the English ones, else those of the first
    language in alphabetical order."""
    for language in (None, "en"):
        chosen = {text for text in texts if getattr(text, "language", None) == language}
        if chosen:
            return chosen
    first = min(text.language for text in texts)
    return {text for text in texts if text.language == first}


def _prefixed(predicate: URIRef) -> str:
    """A property of the scene format as its prefixed name: aff:objectId, rdfs:label ..."""
    return ("rdfs:" if predicate in (RDFS.label, RDFS.comment) else "aff:") + iri_tail(predicate)


def _check_predicates(graph: Graph, node, allowed: set, source: str, where: str) -> None:
    for predicate in sorted(set(graph.predicates(node)) - allowed):
        raise SceneError(f"{source}: {where} has property <{predicate}>, which the scene format does not define")


def iri_tail(node) -> str:
    return re.split(r"[#/:]", str(node))[-1]


def _text(value, predicate: URIRef, source: str, where: str, language: bool = True) -> str | None:
    """The text of ``value`` (a value of ``predicate``, which holds text), or None for None; raise SceneError naming
    ``where`` unless it is a string literal (with a language tag where ``language``): not an IRI, a blank node, a
    number or a date, which would be read as some other text."""
    if value is None:
        return None
    if isinstance(value, Literal) and value.datatype in (None, XSD.string) and (language or not value.language):
        return str(value)
    kind = ("an IRI" if isinstance(value, URIRef) else "a literal with a language tag" if
            isinstance(value, Literal) and value.language else f"a literal of type {iri_tail(value.datatype)}"
            if isinstance(value, Literal) else "a blank node")
    raise SceneError(f"{source}: {where} has {_prefixed(predicate)} {shown(value)!r}, {kind}; give a string, such as "
                     f"{_prefixed(predicate)} \"text\"")


# ---------------------------------------------------------------- Scene values built directly

def check_scene(scene: Scene) -> None:
    """Raise SceneError unless ``scene`` is what make_scene builds: tuple of SceneObject values with valid ids, texts
    and supports, no support cycle, exactly one hand, every touching pair a sorted pair of known ids and every
    support a touching pair. The Python API calls it for every Scene it is given, since a Scene(...) built
    directly skips make_scene's checks. Free for a scene make_scene built; cached per scene (a Scene is immutable)."""
    if scene._checked:
        return
    if not isinstance(scene.objects, tuple) or not isinstance(scene.touching, frozenset):
        raise SceneError(f"scene {shown(scene.name)!r}: objects must be a tuple and touching a frozenset; build scenes "
                         "with reasoner.scene.make_scene")
    try:
        _checked_scene(scene)
    except TypeError:  # unhashable parts: no scene make_scene builds
        raise SceneError(f"scene {shown(scene.name)!r}: its objects and touching pairs must be immutable values; "
                         "build scenes with reasoner.scene.make_scene") from None


@lru_cache(maxsize=256)
def _checked_scene(scene: Scene) -> bool:
    source = f"scene {shown(scene.name)!r}" if isinstance(scene.name, str) else "scene"
    hands = [obj for obj in scene.objects if isinstance(obj, SceneObject) and obj.hand is True]
    if not hands:
        raise SceneError(f"{source} has no hand; build scenes with reasoner.scene.make_scene, which adds the "
                         "robot's hand")
    rebuilt = make_scene(scene.name, scene.objects, scene.touching, scene.comment, scene.clouds, source)
    if rebuilt.touching != scene.touching:
        missing = sorted(rebuilt.touching - scene.touching)
        raise SceneError(f"{source}: its touching pairs must be sorted pairs of object ids"
                         + (f" and hold every support, such as {list(missing[0])}" if missing else "")
                         + "; build scenes with reasoner.scene.make_scene")
    return True
