"""The classification of a scene's object knowledge (reasoner/classification.py, docs/knowledge.md "How a scene is
classified"): asking HermiT once per shape and orbit of the scene's parts gives, probe by probe, the answers of
asking it about every object of the whole scene; parts are independent only without nominals; and the graph
helpers (reasoner/shapes.py) take two graphs or nodes for the same only when a renaming proves it."""

from __future__ import annotations

import dataclasses
import os
import random
import subprocess
import sys

import networkx as nx
import pytest

from reasoner import object_knowledge
from reasoner.classification import assertions_of, classify, fact_graph, independent_parts
from conftest import ROOT
from reasoner.errors import OntologyError, SceneError
from reasoner.hermit import World
from reasoner.vocabulary import ANY_OBJECT, FAILS, HOLDS
from reasoner.scene import scene_from_dict
from reasoner.shapes import Shapes, isomorphism, orbits

CATEGORIES = ["cup", "pot", "lid", "cover", "bowl", "water", "spoon", "spatula", "apple", "box", "plate",
              "breakable part", "mug", "jar"]
RELATIONS = ["contains", "covers", "fitsOver", "partOf"]
CUP = "https://w3id.org/manipulation-affordances/ontology#Cup"


def _random_scene(seed: int) -> dict:
    """Two copies of a random part of four objects (categories and facts among them, some negated, some about a
    category), two objects with only a category, a hand holding three spoons, and a table nothing is said of."""
    rng = random.Random(seed)
    base = []
    for index in range(4):
        item = {"id": f"o{index}"}
        if rng.random() < 0.8:
            item["category"] = rng.choice(CATEGORIES)
        facts = []
        for _ in range(rng.randint(0, 2)):
            other = rng.randrange(4)
            if other == index:
                continue
            fact = [rng.choice(RELATIONS), f"o{other}"]
            facts.append(["not", *fact] if rng.random() < 0.3 else fact)
        if rng.random() < 0.3:
            facts.append(["contains", {"some": rng.choice(["water", "liquid", "loose material"])}])
        if facts:
            item["facts"] = facts
        base.append(item)
    objects, touching = [{"id": "table"}], []
    for copy in "ab":
        for item in base:
            new = {**item, "id": item["id"] + copy}
            if "facts" in item:
                new["facts"] = [[part + copy if isinstance(part, str) and part[:1] == "o" and part[1:].isdigit()
                                 else part for part in fact] for fact in item["facts"]]
                touching += [[new["id"], fact[1]] for fact in new["facts"]
                             if fact[0] not in ("not", "fitsOver") and isinstance(fact[1], str)]
            objects.append(new)
    objects += [{"id": "lone1", "category": rng.choice(CATEGORIES)}, {"id": "lone2", "category": "cup"}]
    objects += [{"id": f"spoon{k}", "category": "spoon"} for k in range(3)]
    objects.append({"id": "hand", "hand": True, "facts": [["holds", f"spoon{k}"] for k in range(3)]})
    touching += [["hand", f"spoon{k}"] for k in range(3)]
    return {"name": f"random {seed}", "objects": objects, "touching": touching}


def _whole_scene_answers(layer, scene, types, facts, probes) -> dict:
    """Each object's answers asked of one HermiT world holding the whole scene, object by object, probe by probe."""
    graph = fact_graph([*scene.ids, ANY_OBJECT], scene.hand, types, facts)
    name = lambda node: f"urn:test:{node}"  # noqa: E731
    answers = {}
    with World(layer.module, layer.digest, assertions_of(graph, name)) as hermit:
        assert hermit.consistent()
        for obj in scene.ids:
            answers[obj] = []
            for probe in probes:
                if probe[0] == "is":
                    ask = lambda negated: ("type", name(obj), probe[1], negated)  # noqa: E731
                elif probe[0] == "some":
                    ask = lambda negated: ("some", name(obj), probe[1], probe[2], negated)  # noqa: E731
                else:
                    ask = lambda negated: ("relation", name(obj), probe[1], name(probe[2]), negated)  # noqa: E731
                outcome = HOLDS if hermit.entails(ask(False)) else FAILS if hermit.entails(ask(True)) else None
                if outcome is not None:
                    answers[obj].append([probe, outcome])
    return answers


def _consistent_random_scenes(kb, count: int):
    """The first ``count`` random scenes (seeds 0, 1, ...) whose knowledge is consistent."""
    layer, found, seed = object_knowledge.knowledge_layer(kb), [], 0
    while len(found) < count:
        scene = scene_from_dict(_random_scene(seed))
        seed += 1
        types, facts, _, _, probes = object_knowledge.asked(layer, scene)
        try:
            answers = classify(layer, scene, types, facts, probes)
        except SceneError:
            continue
        found.append((scene, types, facts, probes, answers))
    return layer, found


def test_classifying_by_shapes_gives_the_answers_of_asking_about_every_object(kb):
    layer, scenes = _consistent_random_scenes(kb, 3)
    for scene, types, facts, probes, answers in scenes:
        assert answers == _whole_scene_answers(layer, scene, types, facts, probes), scene.name
        assert sum(outcome == FAILS for pairs in answers.values() for _, outcome in pairs) > 0


def test_a_covered_pot_can_be_covered_by_nothing_else_whatever_part_the_other_is_in(kb):
    """covers is inverse functional: the lid covers pot_a, so no object of another part covers it (fails across
    parts, found by asserting it), and its twin pot_b's lid is no exception."""
    scene = scene_from_dict({"name": "two pots", "objects": [
        {"id": "table"}, {"id": "pot_a", "category": "pot"}, {"id": "lid_a", "category": "lid", "facts":
                                                               [["covers", "pot_a"]]},
        {"id": "pot_b", "category": "pot"}, {"id": "lid_b", "category": "lid", "facts": [["covers", "pot_b"]]},
        {"id": "plate", "category": "plate"}, {"id": "hand", "hand": True}],
        "touching": [["lid_a", "pot_a"], ["lid_b", "pot_b"]]})
    knowledge = object_knowledge.scene_knowledge(kb, scene)
    covers = object_knowledge.knowledge_layer(kb).relations["covers"][0]
    assert knowledge.outcomes["lid_a"][("value", covers, "pot_a")] == HOLDS
    for other in ("lid_b", "plate", "table", "hand"):
        assert knowledge.outcomes[other][("value", covers, "pot_a")] == FAILS, other
    assert knowledge.outcomes["lid_a"][("value", covers, "pot_b")] == FAILS  # covers is functional too
    assert ("value", covers, "plate") not in knowledge.outcomes["table"]  # nothing says the table cannot


def test_parts_are_independent_only_without_nominals(kb):
    layer = object_knowledge.knowledge_layer(kb)
    scene = scene_from_dict(_random_scene(0))
    types, facts, *_ = object_knowledge.asked(layer, scene)
    graph = fact_graph([*scene.ids, ANY_OBJECT], scene.hand, types, facts)
    parts = independent_parts(layer.module, graph)
    assert len(parts) > 5 and sorted(sum(parts, [])) == sorted(graph)
    assert all(graph.subgraph(part).number_of_nodes() == 1 or nx.is_weakly_connected(graph.subgraph(part))
               for part in parts)
    nominal = ('_:probe <http://www.w3.org/2002/07/owl#hasValue> '
               '<https://w3id.org/manipulation-affordances/ontology#something> .\n')
    assert independent_parts(layer.module + nominal, graph) == [sorted(graph)]


def test_a_module_with_nominals_is_classified_as_one_part_with_the_same_answers(kb):
    """With a nominal in the module the scene is one part; the answers are still those of the whole scene."""
    layer, [(scene, types, facts, probes, answers)] = _consistent_random_scenes(kb, 1)
    restriction = "_:nominalTest"
    aff = "https://w3id.org/manipulation-affordances/ontology#"
    extra = (f"<urn:test:Special> <http://www.w3.org/1999/02/22-rdf-syntax-ns#type> "
             f"<http://www.w3.org/2002/07/owl#Class> .\n"
             f"{restriction} <http://www.w3.org/1999/02/22-rdf-syntax-ns#type> "
             f"<http://www.w3.org/2002/07/owl#Restriction> .\n"
             f"{restriction} <http://www.w3.org/2002/07/owl#onProperty> <{aff}covers> .\n"
             f"{restriction} <http://www.w3.org/2002/07/owl#hasValue> <urn:test:someone> .\n"
             f"<urn:test:Special> <http://www.w3.org/2002/07/owl#equivalentClass> {restriction} .\n")
    nominal = dataclasses.replace(layer, module=layer.module + extra, digest=layer.digest + "-nominal")
    assert classify(nominal, scene, types, facts, probes) == answers


def test_same_shape_only_when_a_renaming_proves_it():
    """Two directed triangles and a directed hexagon look alike to the Weisfeiler-Lehman hash (every node one in,
    one out); they are two shapes, while a relabelled hexagon is the hexagon's shape with a renaming that works."""
    def labelled(edges):
        graph = nx.DiGraph()
        for a, b in edges:
            graph.add_node(a, label="x")
            graph.add_node(b, label="x")
            graph.add_edge(a, b, label="r")
        return graph

    triangles = labelled([(0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 3)])
    hexagon = labelled([(k, (k + 1) % 6) for k in range(6)])
    turned = labelled([((k + 2) % 6 + 10, (k + 3) % 6 + 10) for k in range(6)])
    shapes = Shapes()
    assert shapes.find(triangles)[0] == 0
    assert shapes.find(hexagon)[0] == 1
    index, mapping = shapes.find(turned)
    assert index == 1 and all(hexagon.has_edge(mapping[a], mapping[b]) for a, b in turned.edges)
    assert isomorphism(triangles, hexagon) is None


def _is_automorphism(graph: nx.DiGraph, mapping: dict) -> bool:
    return (sorted(mapping.values()) == sorted(graph)
            and all(graph.nodes[n]["label"] == graph.nodes[mapping[n]]["label"] for n in graph)
            and all(graph.has_edge(mapping[a], mapping[b])
                    and graph.edges[a, b]["label"] == graph.edges[mapping[a], mapping[b]]["label"]
                    for a, b in graph.edges))


@pytest.mark.parametrize("fixed", [(), ("leaf2",)])
def test_orbits_of_a_star_and_a_cycle_with_automorphisms_that_hold(fixed):
    """A hand holding four alike spoons and a spatula: the spoons are one orbit (twins), the hand and the spatula
    their own; fixing a spoon keeps it alone. A directed four-cycle is one orbit (found by the matcher)."""
    star = nx.DiGraph()
    star.add_node("hand", label="hand")
    for k in range(4):
        star.add_node(f"leaf{k}", label="spoon")
        star.add_edge("hand", f"leaf{k}", label="holds")
    star.add_node("spatula", label="spatula")
    star.add_edge("hand", "spatula", label="holds")
    found = orbits(star, fixed)
    for node, (first, automorphism) in found.items():
        assert automorphism[node] == first and _is_automorphism(star, automorphism)
        assert all(automorphism[f] == f for f in fixed)
    spoons = {found[f"leaf{k}"][0] for k in range(4) if f"leaf{k}" not in fixed}
    assert len(spoons) == 1 and found["hand"][0] == "hand" and found["spatula"][0] == "spatula"
    assert all(found[f][0] == f for f in fixed) and spoons != set(fixed)
    cycle = nx.DiGraph()
    for k in range(4):
        cycle.add_node(k, label="x")
    for k in range(4):
        cycle.add_edge(k, (k + 1) % 4, label="r")
    found = orbits(cycle)
    assert {first for first, _ in found.values()} == {0}
    assert all(_is_automorphism(cycle, automorphism) for _, automorphism in found.values())


def test_hermit_asked_from_a_forked_child_is_a_one_line_error(kb):
    """The JVM runs in the process that started it; a child forked after the start is told so in one line."""
    layer = object_knowledge.knowledge_layer(kb)
    with World(layer.module, layer.digest, [("type", "urn:test:a", CUP, False)]) as world:
        assert world.consistent()
    read, write = os.pipe()
    child = os.fork()
    if child == 0:  # pragma: no cover (the child)
        try:
            World(layer.module, layer.digest, [])
            message = "no error"
        except OntologyError as error:
            message = str(error)
        os.write(write, message.encode("utf-8"))
        os._exit(0)
    os.close(write)
    os.waitpid(child, 0)
    message = os.read(read, 4096).decode("utf-8")
    assert "started by a parent process" in message and "\n" not in message


def test_no_java_runtime_is_a_one_line_error(tmp_path):
    """Where JPype finds no JVM, asking HermiT is an OntologyError naming what is missing."""
    code = ("import jpype\n"
            "def missing(*args, **kwargs):\n"
            "    raise jpype.JVMNotFoundException('No JVM shared library file (libjvm.so) found')\n"
            "jpype.startJVM = missing\n"
            "from reasoner.errors import OntologyError\n"
            "from reasoner.hermit import World\n"
            "try:\n"
            "    World('', 'digest', [])\n"
            "except OntologyError as error:\n"
            "    print(error)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert done.stdout.startswith("deciding object knowledge needs Java (HermiT), and no Java runtime was found")
    assert done.stdout.count("\n") == 1


def test_classifications_in_several_threads_give_the_answers_of_one(kb):
    """HermiT's JVM is shared by the process: scenes classified at once from four threads get the answers each gets
    alone (deterministic from one thread or many)."""
    from concurrent.futures import ThreadPoolExecutor

    layer, scenes = _consistent_random_scenes(kb, 3)
    with ThreadPoolExecutor(4) as pool:
        together = list(pool.map(lambda case: classify(layer, *case[:4]), scenes * 2))
    assert together == [case[4] for case in scenes * 2]
