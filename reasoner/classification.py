"""A scene's object knowledge classified by HermiT (docs/knowledge.md, "How a scene is classified"): for every object
and every requirement a knowledge precondition can ask of it (a probe), whether the ontology and the scene's
knowledge entail it (holds), entail its negation (fails), or neither (unknown, left out).

The scene's objects fall into parts, the objects its facts join (lid covers pot): the knowledge module has no
nominals (no ``owl:oneOf``, ``owl:hasValue`` or ``owl:hasKey``), so the models of the parts combine into a model of
the whole, and what is entailed about an object follows from its part alone. Parts of the same shape (the same
categories and facts up to renaming, reasoner/shapes.py) have the same answers, and so have the objects that a
symmetry of a part exchanges. HermiT (reasoner/hermit.py) is asked in one world per shape (its representative
alone: its consistency, its categories, ``x R y`` within it) and one per pair of shapes (the two side by side, a
shape beside a copy of itself: ``x R y`` across parts). Across two parts, ``x R y`` never holds (no fact links
them) and fails exactly when asserting it makes the two parts inconsistent; a part whose object cannot have R to
an object nothing is stated about fails it towards every other part, which saves most such tests. A module with
nominals or keys is classified as one part.
"""

from __future__ import annotations

import json

import networkx as nx

from .conflicts import OutOfTests, minimal_conflict
from .errors import SceneError
from .hermit import World
from .shapes import Shapes, orbits
from .vocabulary import AFF, ANY_OBJECT, FAILS, HOLDS

#: The consistency tests an inconsistency's explanation may take (each a few milliseconds; the error path only).
CONFLICT_TESTS = 64
#: The constructs that tie an individual to the TBox, after which the parts of a scene are no longer independent.
_NOMINALS = ("<http://www.w3.org/2002/07/owl#oneOf>", "<http://www.w3.org/2002/07/owl#hasValue>",
             "<http://www.w3.org/2002/07/owl#hasKey>")


def classify(layer, scene, types: dict, facts: list, probes: list) -> dict:
    """{object: [[probe, "holds"|"fails"], ...]} for every object of ``scene`` (unknown probes left out), the
    probes in the order of ``probes``; SceneError naming the clashing statements if the knowledge is inconsistent.
    ``layer`` is the ontology's reasoner.object_knowledge.KnowledgeLayer (its module, digest and names are read).
    ``types`` maps objects to category IRIs, ``facts`` are (subject, negated, relation IRI, some, target)."""
    graph = fact_graph([*scene.ids, ANY_OBJECT], scene.hand, types, facts)
    parts, shapes, part_of, shape_of = shaped_parts(layer.module, graph)
    try:
        return _answers(_Worlds(layer, shapes), scene, probes, part_of, shape_of)
    except _Inconsistent:
        raise SceneError(f"scene {scene.name!r}: the object knowledge contradicts itself or the ontology (HermiT "
                         f"finds it inconsistent): {_conflict(layer, scene.hand, types, facts, parts)}") from None


class _Inconsistent(Exception):
    """A shape's representative has no model (the scene's knowledge is inconsistent)."""


def independent_parts(module: str, graph: nx.DiGraph) -> list[list[str]]:
    """The objects of a :func:`fact_graph` in parts HermiT can decide apart (sorted): the graph's weakly
    connected components, or all in one when the ``module`` (N-Triples) has nominals or keys."""
    if any(nominal in module for nominal in _NOMINALS):
        return [sorted(graph)]
    return sorted(sorted(part) for part in nx.weakly_connected_components(graph))


def shaped_parts(module: str, graph: nx.DiGraph) -> tuple[list, list, dict, dict]:
    """The :func:`independent_parts` of a fact graph, the representative of each shape among them (graphs), and
    per object its part's number and (its part's shape, its node in that shape's representative)."""
    parts, shapes, part_of, shape_of = independent_parts(module, graph), Shapes(), {}, {}
    for number, part in enumerate(parts):
        index, mapping = shapes.find(graph.subgraph(part).copy())
        for obj in part:
            part_of[obj], shape_of[obj] = number, (index, mapping[obj])
    return parts, shapes.representatives, part_of, shape_of


def fact_graph(objects: list, hand: str, types: dict, facts: list) -> nx.DiGraph:
    """``objects`` as nodes labelled by what is stated about each (categories, being the hand, facts about some
    category), and the facts between two objects as edges labelled by their relations (see :func:`classify`)."""
    somes: dict[str, list] = {}
    relations: dict[tuple, list] = {}
    for subject, negated, relation, some, target in facts:
        if some:
            somes.setdefault(subject, []).append((relation, target, negated))
        else:
            relations.setdefault((subject, target), []).append((relation, negated))
    graph = nx.DiGraph()
    for obj in objects:
        stated = (tuple(types.get(obj, ())), obj == hand, tuple(sorted(somes.get(obj, ()))))
        graph.add_node(obj, stated=stated, label=json.dumps(stated))
    for (subject, target), between in relations.items():
        between = tuple(sorted(between))
        graph.add_edge(subject, target, relations=between, label=json.dumps(between))
    return graph


def assertions_of(graph: nx.DiGraph, name) -> list[tuple]:
    """The hermit.World assertions of ``graph``'s nodes and edges, each node's individual named ``name(node)``."""
    found = []
    for node, data in graph.nodes(data=True):
        categories, hand, somes = data["stated"]
        found.append(("type", name(node), str(AFF.SceneObject), False))
        found += [("type", name(node), iri, False) for iri in categories]
        if hand:
            found.append(("type", name(node), str(AFF.Hand), False))
        found += [("some", name(node), relation, category, negated) for relation, category, negated in somes]
    for subject, target, data in graph.edges(data=True):
        found += [("relation", name(subject), relation, name(target), negated)
                  for relation, negated in data["relations"]]
    found.append(("different", [name(node) for node in graph]))
    return found


class _Worlds:
    """The representatives of a scene's shapes, their orbits, and the HermiT worlds made of them (:meth:`open`)."""

    def __init__(self, layer, representatives: list):
        self.layer, self.representatives = layer, representatives
        self.orbits = [orbits(graph) for graph in representatives]
        self._beside: dict = {}

    def open(self, *shapes: int) -> World:
        """A new world of ``shapes`` (one or two; a shape given twice is two copies, 0 and 1), to use in a with."""
        assertions, members = [], []
        for copy, shape in enumerate(shapes):
            copy = copy if shapes.count(shape) > 1 else 0
            part = assertions_of(self.representatives[shape], lambda node: self.individual(shape, copy, node))
            members += part.pop()[1]
            assertions += part
        assertions.append(("different", members))
        return World(self.layer.module, self.layer.digest, assertions)

    @staticmethod
    def individual(shape: int, copy: int, node: str) -> str:
        return f"urn:afford:shape:{shape}:{copy}:{json.dumps(node)}"

    def beside(self, shape: int, node: str) -> dict:
        """The orbits of the representative of ``shape`` under its automorphisms that fix ``node``."""
        if (shape, node) not in self._beside:
            self._beside[shape, node] = orbits(self.representatives[shape], fixed=(node,))
        return self._beside[shape, node]


def _answers(worlds: _Worlds, scene, probes: list, part_of: dict, shape_of: dict) -> dict:
    """Each object's holds and fails per probe: every object's probes turned into questions about a shape's
    representative (one orbit, or two for x R y), each question asked once, shape by shape and pair by pair."""
    classes = {obj: (shape, *worlds.orbits[shape][node]) for obj, (shape, node) in shape_of.items()}
    plain = classes[ANY_OBJECT][:2]

    def question(obj: str, probe: list) -> tuple:
        shape, first, automorphism = classes[obj]
        if probe[0] != "value":  # ("alone", shape, what is asked of the orbit's first node)
            return ("alone", shape, ("type", first, probe[1]) if probe[0] == "is" else ("some", first, *probe[1:]))
        relation, target = probe[1], probe[2]
        if part_of[obj] == part_of[target]:  # map obj to its orbit's first, then the target as the map moves it
            image = automorphism[shape_of[target][1]]
            return ("alone", shape, ("relation", first, relation, worlds.beside(shape, first)[image][0]))
        return ("across", relation, (shape, first), classes[target][:2])

    asked = {(obj, index): question(obj, probe) for obj in scene.ids for index, probe in enumerate(probes)}
    answers: dict = {}
    alone: dict[int, set] = {}
    for key in set(asked.values()):
        if key[0] == "alone":
            alone.setdefault(key[1], set()).add(key)
    for shape in range(len(worlds.representatives)):  # every shape checked, whatever is asked of it
        with worlds.open(shape) as hermit:
            if not hermit.consistent():
                raise _Inconsistent
            for key in sorted(alone.get(shape, ())):
                answers[key] = _outcome(hermit, worlds, shape, key[2])
    across = sorted({key for key in asked.values() if key[0] == "across"})
    # What fails towards (from) an object nothing is stated about fails towards (from) every object of another part.
    _ask_across(worlds, {("across", r, s, plain) for _, r, s, _ in across}
                | {("across", r, plain, t) for _, r, _, t in across}, answers)
    for key in across:
        _, relation, subject, target = key
        if FAILS in (answers[("across", relation, subject, plain)], answers[("across", relation, plain, target)]):
            answers[key] = FAILS
    _ask_across(worlds, set(across), answers)
    found = {}
    for obj in scene.ids:
        found[obj] = [[probe, answers[asked[obj, index]]] for index, probe in enumerate(probes)
                      if answers[asked[obj, index]] is not None]
    return found


def _outcome(hermit: World, worlds: _Worlds, shape: int, asked: tuple) -> str | None:
    """holds, fails or None for a question about the representative of ``shape`` alone (copy 0)."""
    name = lambda node: worlds.individual(shape, 0, node)  # noqa: E731
    kind = asked[0]
    if kind == "type":
        assertion = lambda negated: ("type", name(asked[1]), asked[2], negated)  # noqa: E731
    elif kind == "some":
        assertion = lambda negated: ("some", name(asked[1]), asked[2], asked[3], negated)  # noqa: E731
    else:
        assertion = lambda negated: ("relation", name(asked[1]), asked[2], name(asked[3]), negated)  # noqa: E731
    if hermit.entails(assertion(False)):
        return HOLDS
    return FAILS if hermit.entails(assertion(True)) else None


def _ask_across(worlds: _Worlds, keys: set, answers: dict) -> None:
    """Answer each ("across", relation, (shape, node), (shape, node)) not answered yet: fails if asserting it makes
    the two representatives side by side inconsistent, else None; one world per pair of shapes, closed after."""
    pairs: dict[tuple, list] = {}
    for key in sorted(keys):
        if key not in answers:
            pairs.setdefault(tuple(sorted((key[2][0], key[3][0]))), []).append(key)
    for pair, asked in sorted(pairs.items()):
        with worlds.open(*pair) as hermit:
            for key in asked:
                _, relation, (subject_shape, subject), (target_shape, target) = key
                copy = 1 if subject_shape == target_shape else 0
                negative = ("relation", worlds.individual(subject_shape, 0, subject), relation,
                            worlds.individual(target_shape, copy, target), True)
                answers[key] = FAILS if hermit.entails(negative) else None


def _conflict(layer, hand: str, types: dict, facts: list, parts: list) -> str:
    """The statements that clash, in words with their subjects: a minimal inconsistent subset (reasoner.conflicts)
    of the first inconsistent part's statements, or that part's subjects past the test budget."""
    def consistent(objects: list, kept_types: dict, kept_facts: list) -> bool:
        graph = fact_graph(objects, hand, kept_types, kept_facts)
        assertions = assertions_of(graph, lambda node: f"urn:afford:object:{node}")
        with World(layer.module, layer.digest, assertions) as hermit:
            return hermit.consistent()

    for part in parts:
        objects = [obj for obj in part if obj != ANY_OBJECT]
        inside = set(objects)
        part_types = {obj: iris for obj, iris in types.items() if obj in inside}
        part_facts = [fact for fact in facts if fact[0] in inside]
        if consistent(objects, part_types, part_facts):
            continue
        statements = [("is", obj, iri) for obj, iris in sorted(part_types.items()) for iri in iris]
        statements += [("fact", fact) for fact in part_facts]

        def subset_consistent(subset: list) -> bool:
            kept_types: dict = {}
            for statement in subset:
                if statement[0] == "is":
                    kept_types.setdefault(statement[1], []).append(statement[2])
            return consistent(objects, kept_types, [s[1] for s in subset if s[0] == "fact"])

        try:
            found = minimal_conflict(statements, subset_consistent, CONFLICT_TESTS, known_inconsistent=True)
        except OutOfTests:
            found = None
        if found:
            return _in_words(layer, found)
        stated = sorted({subject for subject, *_ in part_facts} | {obj for obj, iris in part_types.items() if iris})
        return f"it is stated about {', '.join(stated)}"
    return "no part of it is inconsistent alone"  # not reached: the parts' models would combine into one


def _in_words(layer, found: list) -> str:
    """Clashing statements ("is" and "fact" tuples) in words, with their subjects."""
    categories = {iri: name for name, iri in layer.categories.items()}  # a label wins over a local name
    relations = {iri: name for name, (iri, _) in layer.relations.items()}
    words, subjects = [], []
    for statement in found:
        if statement[0] == "is":
            _, obj, iri = statement
            name = categories[iri]
            words.append(f"{obj} is {'an' if name[0] in 'aeiou' else 'a'} {name}")
        else:
            obj, negated, relation, some, target = statement[1]
            said = f"{obj} {relations[relation]} {'some ' + categories[target] if some else target}"
            words.append(f"not ({said})" if negated else said)
        subjects.append(obj)
    clash = "this cannot hold: " if len(words) == 1 else "these cannot hold together: "
    return clash + "; ".join(words) + f" (about {', '.join(dict.fromkeys(subjects))})"
