"""The object-knowledge layer of the ontology (docs/knowledge.md): categories and object relations with labels and
comments, each knowledge action's preconditions as data that queries/knowledge_preconditions.rq reads, what HermiT
makes of a scene that states knowledge (consistent, and every precondition decided, refuted or left open), the
contradictions the layer catches, and the SOMA alignment."""

import re
import shutil
import subprocess
from pathlib import Path

import pytest
from rdflib import BNode, Graph, Literal, URIRef
from rdflib.collection import Collection
from rdflib.namespace import OWL, RDF, RDFS

from conftest import ROOT
from reasoner import queries
from reasoner.knowledge import DEFAULT_ONTOLOGY
from reasoner.object_knowledge import knowledge_module
from reasoner.vocabulary import AFF, local_name

#: The seven actions Table 2 marks "n" and the two Table 1 additions that need knowledge too.
KNOWLEDGE_ACTIONS = {"stir", "lever", "break_off", "uncover_by_pick_and_place", "uncover_by_pushing", "put_over",
                     "push_over", "pipetting", "pour"}
#: Each action's preconditions: (role, requirement), a requirement being ("category", C), ("relation", R, "role", T)
#: or ("relation", R, "category", C). The design of docs/knowledge.md, pinned.
EXPECTED = {
    "stir": {("main", ("category", "Container")), ("main", ("relation", "contains", "category", "Substance")),
             ("hand", ("relation", "holds", "category", "StirringTool"))},
    "lever": {("hand", ("relation", "holds", "category", "LeverTool")), ("main", ("category", "RigidObject"))},
    "break_off": {("main", ("category", "BreakablePart")), ("main", ("relation", "partOf", "role", "primary"))},
    "uncover_by_pick_and_place": {("main", ("relation", "covers", "role", "primary"))},
    "uncover_by_pushing": {("main", ("relation", "covers", "role", "primary"))},
    "put_over": {("main", ("category", "Cover")), ("main", ("relation", "fitsOver", "role", "secondary"))},
    "push_over": {("main", ("category", "Toppleable"))},
    "pipetting": {("main", ("category", "Pipette")), ("load", ("category", "Liquid"))},
    "pour": {("main", ("relation", "contains", "role", "load")), ("load", ("category", "Substance"))},
}
RELATIONS = {"contains", "covers", "fitsOver", "holds", "partOf"}
# a template: {role} placeholders, {{ and }} for literal braces, no other brace
TEMPLATE_PART = re.compile(r"\{\{|\}\}|\{([a-z_][a-z0-9_]*)\}|([{}])")
ALIGNMENT = ROOT / "ontology" / "soma-alignment.owl"
XSD_BOOLEAN = URIRef("http://www.w3.org/2001/XMLSchema#boolean")
SOMA = "http://www.ease-crc.org/ont/SOMA.owl#"
DUL = "http://www.ontologydesignpatterns.org/ont/dul/DUL.owl#"


@pytest.fixture(scope="module")
def graph():
    g = Graph()
    g.parse(DEFAULT_ONTOLOGY, format="xml")
    return g


@pytest.fixture(scope="module")
def preconditions(kb):
    return queries.run("knowledge_preconditions", kb.graph)


def categories(graph) -> set:
    return {c for c in graph.transitive_subjects(RDFS.subClassOf, AFF.PhysicalObject) if isinstance(c, URIRef)}


def placeholders(template: str) -> set:
    """The roles a reason template names; AssertionError on a stray brace."""
    names = set()
    for match in TEMPLATE_PART.finditer(template):
        assert match.group(2) is None, f"stray brace in {template!r}"
        if match.group(1):
            names.add(match.group(1))
    return names


# ---------------------------------------------------------------- the preconditions, as the reasoner reads them

def test_the_query_finds_the_preconditions_of_exactly_the_knowledge_actions(kb, preconditions):
    assert {local_name(row.action) for row in preconditions} == KNOWLEDGE_ACTIONS
    # the text summary stays beside the structured preconditions (aff:requiresKnowledge), on the same actions
    assert {action.id for action in kb.actions if action.knowledge} == KNOWLEDGE_ACTIONS


def test_each_action_has_the_preconditions_of_the_design(preconditions):
    found: dict = {}
    for row in preconditions:
        if row.category is not None:
            requirement = ("category", local_name(row.category))
        elif row.towardsRole is not None:
            requirement = ("relation", local_name(row.relation), "role", local_name(row.towardsRole))
        else:
            requirement = ("relation", local_name(row.relation), "category", local_name(row.towardsCategory))
        found.setdefault(local_name(row.action), set()).add((local_name(row.role), requirement))
    assert found == EXPECTED


def test_every_precondition_has_the_fields_the_reasoner_needs(kb, graph, preconditions):
    known = categories(graph)
    relations = set(graph.transitive_subjects(RDFS.subPropertyOf, AFF.objectRelation)) - {AFF.objectRelation}
    seen = set()
    for row in preconditions:
        action = kb.action(local_name(row.action))
        name = local_name(row.precondition)
        assert row.precondition not in seen, f"{name}: a field has two values"  # one row per precondition
        seen.add(row.precondition)
        assert (row.precondition, RDF.type, AFF.KnowledgePrecondition) in graph, name
        assert row.label is not None, name
        bound = {binding.role for binding in action.bindings}
        assert (row.role, RDF.type, AFF.ObjectRole) in graph and local_name(row.role) in bound, name
        # a class, or a relation towards a role or towards a class: exactly one of the three forms
        assert (row.category is None) != (row.relation is None), name
        if row.category is not None:
            assert row.category in known, name
            assert row.towardsRole is None and row.towardsCategory is None, name
        else:
            assert row.relation in relations, name
            assert (row.towardsRole is None) != (row.towardsCategory is None), name
            if row.towardsRole is not None:
                assert local_name(row.towardsRole) in bound and row.towardsRole != row.role, name
            else:
                assert row.towardsCategory in known, name
        assert row.negated is None or row.negated.datatype == XSD_BOOLEAN, name
        for template in (row.ifHolds, row.ifFails, row.ifUnknown):
            assert isinstance(template, Literal) and template.language == "en" and str(template).strip(), name
            names = placeholders(str(template))
            assert names and names <= bound, f"{name}: {template!r} names roles the action does not bind"
            assert local_name(row.role) in names, f"{name}: {template!r} does not name the object it is about"


def test_each_knowledge_action_writes_its_decision_in_its_comment(graph, preconditions):
    for action in KNOWLEDGE_ACTIONS:
        comment = str(graph.value(AFF[action], RDFS.comment))
        assert "Knowledge precondition" in comment and "decision" in comment, action
        for row in preconditions:
            if local_name(row.action) == action:
                assert local_name(row.precondition) in comment, (action, row.precondition)
                assert graph.value(row.precondition, RDFS.comment) is not None, row.precondition


# ---------------------------------------------------------------- the vocabulary: categories and relations

def test_every_category_has_a_label_and_a_comment(graph, kb):
    found = categories(graph)
    assert {AFF[name] for name in ("PhysicalObject", "Container", "Liquid", "Substance", "Lid", "Cover", "Tool",
                                   "StirringTool", "Spoon", "LeverTool", "BreakablePart", "Bowl", "Cup", "Mug",
                                   "Pot", "Toppleable", "Pipette", "EmptyContainer")} <= found
    labels = []
    for category in found:
        label, comment = graph.value(category, RDFS.label), graph.value(category, RDFS.comment)
        assert label is not None and label.language == "en" and str(label) == str(label).strip().lower(), category
        assert comment is not None and len(str(comment)) > 10, category
        labels.append(str(label))
    # a scene names a category by its label: each label names one category, and none is an action's label
    assert len(labels) == len(set(labels))
    assert not set(labels) & {action.label for action in kb.actions}


def test_the_category_queries_list_them(kb, graph):
    rows = queries.run("object_categories", kb.graph)
    assert {row.category for row in rows} == categories(graph)
    relations = {local_name(row.relation): row for row in queries.run("object_relations", kb.graph)}
    assert set(relations) == RELATIONS
    assert {name for name, row in relations.items() if row.touching.toPython()} == RELATIONS - {"fitsOver"}


def test_the_object_relations(graph):
    for name in RELATIONS:
        prop = AFF[name]
        assert (prop, RDF.type, OWL.ObjectProperty) in graph
        assert graph.value(prop, RDFS.label) is not None and graph.value(prop, RDFS.comment) is not None
    assert (AFF.covers, RDF.type, OWL.FunctionalProperty) in graph  # a lid covers one object
    assert (AFF.covers, RDF.type, OWL.InverseFunctionalProperty) in graph
    assert (AFF.partOf, RDF.type, OWL.FunctionalProperty) in graph
    # a liquid is no container (the OWL API writes a disjointness either way round)
    assert {(AFF.Substance, OWL.disjointWith, AFF.SolidObject), (AFF.SolidObject, OWL.disjointWith, AFF.Substance)} & set(
        graph.triples((None, OWL.disjointWith, None)))


# ---------------------------------------------------------------- HermiT on scenes that state knowledge

SCENE = "urn:affordances:scene:knowledge"


def scene_graph(types: dict, facts=()) -> Graph:
    """The ontology with a scene asserted as rdflib triples: {object: [categories]} (the hand is typed aff:Hand),
    facts (subject, relation, object), and the objects pairwise different, as a scene's objects are."""
    g = Graph()
    g.parse(DEFAULT_ONTOLOGY, format="xml")
    node = {name: URIRef(f"{SCENE}#{name}") for name in types}
    for name, classes in types.items():
        g.add((node[name], RDF.type, OWL.NamedIndividual))
        g.add((node[name], RDF.type, AFF.SceneObject))
        g.add((node[name], AFF.objectId, Literal(name)))
        for category in classes:
            g.add((node[name], RDF.type, AFF[category]))
    for subject, relation, obj in facts:
        g.add((node[subject], AFF[relation], node[obj]))
    different = BNode()
    members = BNode()
    Collection(g, members, list(node.values()))
    g.add((different, RDF.type, OWL.AllDifferent))
    g.add((different, OWL.distinctMembers, members))
    return g


def write(g: Graph, path: Path) -> Path:
    g.serialize(path, format="xml")
    return path


KITCHEN = {"table": [], "hand": ["Hand"], "spoon": ["Spoon"], "cup": ["Cup"], "water": ["Water"], "pot": ["Pot"],
           "lid": ["Lid"], "mug": ["Mug", "EmptyContainer"], "jar": ["Jar"], "apple": ["Apple"], "plate": ["Plate"],
           "bottle": ["Bottle"], "bar": [], "square": ["BreakablePart"]}
KITCHEN_FACTS = [("cup", "contains", "water"), ("lid", "covers", "pot"), ("hand", "holds", "spoon"),
                 ("square", "partOf", "bar")]


def test_hermit_classifies_a_scene_with_knowledge_and_decides_each_precondition_three_ways(tmp_path):
    """One HermiT run over the knowledge module of the ontology and a kitchen scene: a precondition holds when the knowledge entails it,
    fails when it entails its negation, and is unknown otherwise. Each asked expression is a probe class P ≡ Q with
    its complement N ≡ not Q, as a reasoner may ask them (docs/knowledge.md, "Deciding a precondition")."""
    import owlready2

    path = write(knowledge_module(scene_graph(KITCHEN, KITCHEN_FACTS)), tmp_path / "kitchen.owl")
    world = owlready2.World()
    onto = world.get_ontology(path.resolve().as_uri()).load()
    aff = world.get_namespace(str(AFF))
    obj = {name: world[f"{SCENE}#{name}"] for name in KITCHEN}
    asked = {
        "container": aff.Container,
        "holds_substance": aff.contains.some(aff.Substance),
        "holds_stirring_tool": aff.holds.some(aff.StirringTool),
        "covers_pot": aff.covers.value(obj["pot"]),
        "covers_cup": aff.covers.value(obj["cup"]),
        "toppleable": aff.Toppleable,
        "rigid": aff.RigidObject,
        "part_of_bar": aff.partOf.value(obj["bar"]),
        "part_of_plate": aff.partOf.value(obj["plate"]),
    }
    probes = {}
    with onto:
        for name, expression in asked.items():
            yes = owlready2.types.new_class(f"probe_{name}", (owlready2.Thing,))
            yes.equivalent_to.append(expression)
            no = owlready2.types.new_class(f"probe_not_{name}", (owlready2.Thing,))
            no.equivalent_to.append(owlready2.Not(expression))
            probes[name] = (yes, no)
        owlready2.sync_reasoner_hermit(world, infer_property_values=False, debug=0)  # raises if inconsistent

    def decided(subject, name):
        yes, no = probes[name]
        holds, fails = isinstance(obj[subject], yes), isinstance(obj[subject], no)
        assert not (holds and fails)
        return "holds" if holds else "fails" if fails else "unknown"

    expected = {
        # stir: the cup is a container with water in it; a mug is a container because the ontology says so
        ("cup", "container"): "holds", ("mug", "container"): "holds", ("apple", "container"): "fails",
        ("table", "container"): "unknown",
        ("cup", "holds_substance"): "holds", ("mug", "holds_substance"): "fails",  # an empty container
        ("apple", "holds_substance"): "fails",  # only containers contain
        ("jar", "holds_substance"): "unknown",  # a jar whose contents nobody stated
        ("hand", "holds_stirring_tool"): "holds", ("table", "holds_stirring_tool"): "unknown",
        # uncover: the lid covers the pot, so (covers being functional) not the cup
        ("lid", "covers_pot"): "holds", ("lid", "covers_cup"): "fails",
        ("plate", "covers_pot"): "fails",  # inverse functional: the pot has its cover, the lid
        ("plate", "covers_cup"): "unknown",
        ("apple", "covers_pot"): "fails",  # a fruit is no cover
        # push over, lever
        ("bottle", "toppleable"): "holds", ("mug", "toppleable"): "holds", ("plate", "toppleable"): "fails",
        ("apple", "toppleable"): "unknown", ("cup", "rigid"): "holds", ("water", "rigid"): "fails",
        ("apple", "rigid"): "unknown",
        # break off: the square is part of the bar, so (partOf being functional) not of the plate
        ("square", "part_of_bar"): "holds", ("square", "part_of_plate"): "fails", ("apple", "part_of_bar"): "unknown",
    }
    assert {key: decided(*key) for key in expected} == expected


CONTRADICTIONS = {
    "a lid covering two containers": ({"lid": ["Lid"], "pot": ["Pot"], "cup": ["Cup"]},
                                      [("lid", "covers", "pot"), ("lid", "covers", "cup")]),
    "a liquid that is a container": ({"water": ["Liquid", "Container"]}, []),
    "an empty cup with water in it": ({"cup": ["Cup", "EmptyContainer"], "water": ["Water"]},
                                      [("cup", "contains", "water")]),
}


@pytest.mark.parametrize("case", ["the kitchen", *CONTRADICTIONS])
def test_hermit_on_the_whole_ontology_with_a_scene(case, tmp_path, monkeypatch):
    """The kitchen scene is consistent with the whole ontology (not only its knowledge module); each contradiction
    is inconsistent (reasoner.consistency, as `afford check` runs HermiT)."""
    from reasoner.consistency import check_consistency

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))  # the knowledge base caches what it reads
    types, facts = CONTRADICTIONS.get(case, (KITCHEN, KITCHEN_FACTS))
    report = check_consistency(write(scene_graph(types, facts), tmp_path / "scene.owl"))
    assert report.consistent == (case == "the kitchen"), str(report)


# ---------------------------------------------------------------- the SOMA alignment

@pytest.fixture(scope="module")
def alignment():
    g = Graph()
    g.parse(ALIGNMENT, format="xml")
    return g


def external(term) -> bool:
    return isinstance(term, URIRef) and str(term).startswith((SOMA, DUL))


def named_terms(g: Graph, node) -> set:
    """The IRIs of a class expression (a named class, or a restriction's property and filler)."""
    if isinstance(node, URIRef):
        return {node}
    return {t for p in (OWL.onProperty, OWL.someValuesFrom) for t in g.objects(node, p)}


def test_the_alignment_imports_nothing_and_relates_only_our_terms_to_somas(alignment, graph):
    ontologies = list(alignment.subjects(RDF.type, OWL.Ontology))
    assert ontologies == [URIRef("https://w3id.org/manipulation-affordances/soma-alignment")]
    assert not list(alignment.objects(None, OWL.imports))  # nothing fetched over the network
    mappings = [(s, p, o) for p in (RDFS.subClassOf, OWL.equivalentClass, RDFS.subPropertyOf)
                for s, o in alignment.subject_objects(p)]
    assert len(mappings) >= 20
    for s, p, o in mappings:
        ends = named_terms(alignment, s) | named_terms(alignment, o)
        ours = {t for t in ends if str(t).startswith(str(AFF))}
        assert ours and any(external(t) for t in ends), (s, p, o)
        for term in ours:  # every term of ours it names is one the ontology defines
            assert (term, RDFS.label, None) in graph, term


def test_every_mapping_names_somas_term_its_file_and_definition(alignment):
    annotated = {}
    for axiom in alignment.subjects(RDF.type, OWL.Axiom):
        key = (alignment.value(axiom, OWL.annotatedSource), alignment.value(axiom, OWL.annotatedProperty),
               alignment.value(axiom, OWL.annotatedTarget))
        annotated[key] = str(alignment.value(axiom, RDFS.comment))
    for p in (RDFS.subClassOf, OWL.equivalentClass, RDFS.subPropertyOf):
        for s, o in alignment.subject_objects(p):
            comment = annotated.get((s, p, o)) or annotated.get((o, p, s))  # an equivalence either way round
            assert comment, (s, p, o)
            for term in named_terms(alignment, s) | named_terms(alignment, o):
                if external(term):
                    prefix = "SOMA" if str(term).startswith(SOMA) else "DUL"
                    assert f"{prefix}:{local_name(term)}" in comment, (term, comment)
            assert re.search(r"github\.com/ease-crc/soma/blob/[0-9a-f]{40}/owl/[A-Za-z-]+\.owl", comment), comment
            assert "Mapping:" in comment


def test_the_alignment_is_in_the_owl_apis_form(tmp_path):
    bash = shutil.which("bash")
    assert bash
    copy = tmp_path / ALIGNMENT.name
    shutil.copyfile(ALIGNMENT, copy)
    run = subprocess.run([bash, str(ROOT / "scripts" / "owlapi-save.sh"), str(copy)], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stderr.strip()
    assert copy.read_bytes() == ALIGNMENT.read_bytes(), "run scripts/owlapi-save.sh ontology/soma-alignment.owl"
