"""Object knowledge (docs/knowledge.md): the categories and facts a scene states about its objects, classified by
HermiT against the ontology's knowledge module, and the knowledge preconditions of the actions that touching alone
cannot decide, each holding, failing or unknown for a binding (an open world: an unknown fact is not a false one).

Three steps, each cached: the ontology's knowledge layer (its categories, object relations, preconditions and the
module HermiT reasons with) is read once per knowledge base; a scene's knowledge is resolved against it (category
names and relations checked, labels taken as categories when asked); and the classification, one HermiT run over the
module, the scene's individuals and a pair of probe classes (Q and not Q) per requirement the preconditions can ask,
is kept on disk by the SHA-256 of the module and of the scene's knowledge, so that an analysis whose knowledge did
not change starts no Java. Touching does not enter the classification (docs/knowledge.md, "Only knowledge").
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import tempfile
from contextlib import redirect_stderr
from dataclasses import dataclass
from functools import lru_cache
from itertools import count
from pathlib import Path
from typing import Iterator

from rdflib import BNode, Graph, Literal, URIRef
from rdflib.collection import Collection
from rdflib.namespace import OWL, RDF, RDFS

from . import queries
from .cache_files import cache_root, read_entry, write_entry
from .conflicts import OutOfTests, minimal_conflict
from .errors import OntologyError, SceneError
from .knowledge import KnowledgeBase
from .scene import Fact, Scene, scene_namespace
from .vocabulary import AFF

HOLDS, FAILS, UNKNOWN = "holds", "fails", "unknown"
#: {role} in a reason template; {{ and }} stand for braces (docs/knowledge.md, "Template syntax").
TEMPLATE_PART = re.compile(r"\{\{|\}\}|\{([a-z_][a-z0-9_]*)\}|([{}])")
#: The version of the classification cache's entries.
CACHE_VERSION = 2
#: The probe target that stands for every object nothing is stated about (no object id can spell it): HermiT knows
#: the same of each such object, so one individual answers for all of them, and an R value y probe is asked only
#: for the objects knowledge is stated about or that a fact names (a scene of n objects asks far fewer than n).
ANY_OBJECT = "*"
#: The HermiT runs an inconsistency's explanation may take (each about a second; the error path only).
CONFLICT_TESTS = 24


@dataclass(frozen=True)
class Precondition:
    """One knowledge precondition of an action: the ``role`` whose object it is about, and what it requires of it:
    the category ``category``, or the ``relation`` to the object bound to ``towards_role`` or to some object of
    ``towards_category`` (IRIs); ``negated`` turns it round; the reasons in words, templates over role names."""

    iri: str
    action: str
    role: str
    category: str | None
    relation: str | None
    towards_role: str | None
    towards_category: str | None
    negated: bool
    if_holds: str
    if_fails: str
    if_unknown: str

    def probe(self, bindings: dict[str, str]) -> tuple[str, ...] | None:
        """The requirement asked of the bound object as a probe key, or None when the role it points to is unbound."""
        if self.category is not None:
            return ("is", self.category)
        if self.towards_category is not None:
            return ("some", self.relation, self.towards_category)
        target = bindings.get(self.towards_role)
        return None if target is None else ("value", self.relation, target)


@dataclass(frozen=True, eq=False)
class KnowledgeLayer:
    """The ontology's knowledge layer: categories by name (label and local name) with their IRIs, object relations
    by local name with their IRI and whether they imply touching, the preconditions of each action (by id), the
    knowledge module (N-Triples) and its digest."""

    categories: dict
    relations: dict
    preconditions: dict
    module: str
    digest: str


@dataclass(frozen=True, eq=False)
class SceneKnowledge:
    """A scene's knowledge decided: the layer, each object's outcome per probe (``holds`` or ``fails``; a probe
    absent is unknown), and notes on what was assumed (labels taken as categories)."""

    layer: KnowledgeLayer
    outcomes: dict
    notes: tuple[str, ...]
    probed: frozenset = frozenset()  # the objects asked about as R value y targets; the others are ANY_OBJECT

    def judge(self, action: str, bindings: dict[str, str]) -> list[tuple[str, str]] | None:
        """Each knowledge precondition of ``action`` under ``bindings`` as (outcome, reason in words), or None when
        the ontology gives the action none."""
        found = self.layer.preconditions.get(action)
        if not found:
            return None
        judged = []
        for precondition in found:
            subject = bindings.get(precondition.role)
            key = precondition.probe(bindings)
            if key is not None and key[0] == "value" and key[2] not in self.probed:
                key = (*key[:2], ANY_OBJECT)
            outcome = UNKNOWN if subject is None or key is None else self.outcomes.get(subject, {}).get(key, UNKNOWN)
            if precondition.negated and outcome != UNKNOWN:
                outcome = FAILS if outcome == HOLDS else HOLDS
            template = {HOLDS: precondition.if_holds, FAILS: precondition.if_fails,
                        UNKNOWN: precondition.if_unknown}[outcome]
            judged.append((outcome, fill(template, bindings)))
        return judged


def fill(template: str, bindings: dict[str, str]) -> str:
    """A reason template with each {role} replaced by the id of the object bound to it (unbound: the role's name)."""
    return TEMPLATE_PART.sub(lambda m: "{" if m.group(0) == "{{" else "}" if m.group(0) == "}}"
                             else bindings.get(m.group(1), m.group(1).replace("_", " ")), template)


@lru_cache(maxsize=64)
def has_knowledge(scene: Scene) -> bool:
    """Whether any object of ``scene`` states a category or a fact (cached per scene)."""
    return any(obj.categories or obj.facts for obj in scene.objects)


def scene_knowledge(kb: KnowledgeBase, scene: Scene, categories_from_labels: bool = False) -> SceneKnowledge:
    """The knowledge of ``scene`` decided against ``kb``'s knowledge layer (see the module docstring); SceneError for
    a category or relation the ontology lacks, a fact the layers contradict, or knowledge HermiT finds
    inconsistent; OntologyError for an ontology without a knowledge layer or with a malformed precondition."""
    return _decided(kb, scene, categories_from_labels)


@lru_cache(maxsize=64)
def _decided(kb: KnowledgeBase, scene: Scene, categories_from_labels: bool) -> SceneKnowledge:
    layer = knowledge_layer(kb)
    types, facts, notes = _resolved(layer, scene, categories_from_labels)
    targets = sorted({obj for obj, iris in types.items() if iris} | {scene.hand}  # the hand is typed aff:Hand
                     | {subject for subject, *_ in facts} | {fact[4] for fact in facts if not fact[3]})
    probes = _probes(layer, targets)
    key = hashlib.sha256(json.dumps([layer.digest, sorted(types.items()), sorted(facts), probes],
                                    ensure_ascii=False).encode("utf-8")).hexdigest()
    cache = _cache_file(key)
    cached = read_entry(cache, key)
    if cached is None:
        cached = _classify(layer, scene, types, facts, probes)
        write_entry(cache, key, cached)
    outcomes = {obj: {tuple(probe): outcome for probe, outcome in pairs} for obj, pairs in cached.items()}
    return SceneKnowledge(layer, outcomes, notes, frozenset(targets))


@lru_cache(maxsize=8)
def knowledge_layer(kb: KnowledgeBase) -> KnowledgeLayer:
    """The knowledge layer of ``kb``'s ontology, read with queries/object_categories.rq, object_relations.rq and
    knowledge_preconditions.rq; OntologyError for a precondition that lacks a part or has a bad template."""
    graph = kb.graph
    categories = {}
    for row in queries.run("object_categories", graph):
        iri = str(row.category)
        categories.setdefault(iri.rsplit("#", 1)[-1], iri)
        if row.label is not None:
            categories.setdefault(str(row.label), iri)
    relations = {str(row.relation).rsplit("#", 1)[-1]: (str(row.relation), bool(row.touching))
                 for row in queries.run("object_relations", graph)}
    roles = {action.id: {binding.role for binding in action.bindings} for action in kb.actions}
    preconditions: dict[str, list[Precondition]] = {}
    for row in queries.run("knowledge_preconditions", graph):
        action = str(row.action).rsplit("#", 1)[-1]
        preconditions.setdefault(action, []).append(_precondition(row, action, roles.get(action, set()), kb.source))
    module = knowledge_module(graph)
    text = module.serialize(format="nt")
    text = "".join(sorted(text.splitlines(keepends=True)))
    return KnowledgeLayer(categories, relations, {a: tuple(p) for a, p in preconditions.items()}, text,
                          hashlib.sha256(text.encode("utf-8")).hexdigest())


def _precondition(row, action: str, roles: set[str], source: str) -> Precondition:
    """One row of knowledge_preconditions.rq as a Precondition; OntologyError naming what is wrong with it."""
    name = str(row.precondition)
    local = lambda value: None if value is None else str(value).rsplit("#", 1)[-1]  # noqa: E731
    role, towards = local(row.role), local(row.towardsRole)
    if role is None or (row.category is None) == (row.relation is None) \
            or (row.relation is not None and (towards is None) == (row.towardsCategory is None)):
        raise OntologyError(f"{source}: knowledge precondition {name} needs a role and exactly one of a category "
                            "and a relation (with exactly one of a role and a category it points to)")
    texts = []
    for value in (row.ifHolds, row.ifFails, row.ifUnknown):
        if value is None:
            raise OntologyError(f"{source}: knowledge precondition {name} lacks one of its three reasons")
        for part in TEMPLATE_PART.finditer(str(value)):
            if part.group(2) or (part.group(1) and part.group(1) not in roles):
                raise OntologyError(f"{source}: knowledge precondition {name}: its reason {str(value)!r} has "
                                    f"{part.group(0)!r}, which is no role of {action}")
        texts.append(str(value))
    for needed in (role, towards):
        if needed is not None and needed not in roles:
            raise OntologyError(f"{source}: knowledge precondition {name} is about the role {needed!r}, which "
                                f"{action} does not bind")
    return Precondition(name, action, role, None if row.category is None else str(row.category),
                        None if row.relation is None else str(row.relation), towards,
                        None if row.towardsCategory is None else str(row.towardsCategory),
                        bool(row.negated) if row.negated is not None else False, *texts)


def knowledge_module(graph: Graph) -> Graph:
    """The part of an ontology graph that the knowledge layer reasons with: the categories, the object relations,
    touching and the scene vocabulary, each with the blank nodes (restrictions, lists) it refers to; labels and
    comments left out. The action individuals share no term with it, and HermiT realizes a scene against it in
    seconds where the whole ontology, with its 1,600 individuals of event chains, takes minutes once complement
    classes are asked (docs/knowledge.md)."""
    terms = (set(graph.transitive_subjects(RDFS.subClassOf, AFF.PhysicalObject))
             | set(graph.transitive_subjects(RDFS.subPropertyOf, AFF.touches))
             | set(graph.transitive_subjects(RDFS.subPropertyOf, AFF.objectRelation))
             | {AFF.SceneObject, AFF.Hand, AFF.objectId}
             | set(graph.subjects(RDF.type, AFF.SceneObject)) | set(graph.subjects(RDF.type, OWL.AllDifferent)))
    module = Graph()
    for ontology in graph.subjects(RDF.type, OWL.Ontology):
        module.add((ontology, RDF.type, OWL.Ontology))
    pending, seen = list(terms), set()
    while pending:
        subject = pending.pop()
        if subject in seen:
            continue
        seen.add(subject)
        for p, o in graph.predicate_objects(subject):
            if p not in (RDFS.label, RDFS.comment):
                module.add((subject, p, o))
                if isinstance(o, BNode):
                    pending.append(o)
    return module


def _resolved(layer: KnowledgeLayer, scene: Scene, from_labels: bool):
    """The scene's knowledge with IRIs: {object: sorted category IRIs}, the facts as (subject, negated, relation IRI,
    some, target), and the notes; SceneError for an unknown name or a fact the touching layer contradicts."""
    types, facts, notes = {}, [], []
    hand = scene.hand
    for obj in scene.objects:
        names = list(obj.categories)
        if from_labels and not names and obj.label is not None:
            match = _category(layer, obj.label.strip(), ignore_case=True)
            if match is not None:
                names = [match]
                notes.append(f"{obj.id}: the label {obj.label!r} is taken as its category")
        iris = set()
        for name in names:
            match = _category(layer, name)
            if match is None:
                raise SceneError(f"scene {scene.name!r}: object {obj.id!r} names the category {name!r}, which the "
                                 "ontology lacks (its categories: queries/object_categories.rq)")
            iris.add(layer.categories[match])
        types[obj.id] = sorted(iris)
        for fact in obj.facts:
            facts.append(_resolved_fact(layer, scene, obj.id, fact, hand))
    return types, sorted(facts), tuple(notes)


def _category(layer: KnowledgeLayer, name: str, ignore_case: bool = False) -> str | None:
    """The key of ``layer.categories`` (a label or local name) that ``name`` is, or None."""
    if name in layer.categories:
        return name
    if ignore_case:
        folded = {key.casefold(): key for key in layer.categories}
        return folded.get(name.casefold())
    return None


def _resolved_fact(layer: KnowledgeLayer, scene: Scene, subject: str, fact: Fact, hand: str) -> tuple:
    where = f"scene {scene.name!r}: object {subject!r}"
    if fact.relation not in layer.relations:
        raise SceneError(f"{where} states the relation {fact.relation!r}, which the ontology lacks (its object "
                         f"relations: {', '.join(sorted(layer.relations))})")
    iri, touching = layer.relations[fact.relation]
    if fact.relation == "holds" and subject != hand:
        raise SceneError(f"{where}: only the hand holds things, and {subject!r} is not the scene's hand")
    if fact.some:
        target = _category(layer, fact.target)
        if target is None:
            raise SceneError(f"{where}: fact about some {fact.target!r}, a category the ontology lacks")
        target = layer.categories[target]
    else:
        target = fact.target
        if touching and not fact.negated and (min(subject, target), max(subject, target)) not in scene.touching:
            raise SceneError(f"{where}: {subject} {fact.relation} {target} means they touch, but the scene does not "
                             f"say so; add [{subject!r}, {target!r}] to 'touching'")
    return (subject, fact.negated, iri, fact.some, target)


def _probes(layer: KnowledgeLayer, targets: list[str]) -> list[list[str]]:
    """Every requirement the preconditions can ask, as probe keys (lists, for JSON), with R value y for each of
    ``targets`` (the objects knowledge is stated about or named by a fact) and ANY_OBJECT."""
    found = set()
    for preconditions in layer.preconditions.values():
        for precondition in preconditions:
            if precondition.category is not None:
                found.add(("is", precondition.category))
            elif precondition.towards_category is not None:
                found.add(("some", precondition.relation, precondition.towards_category))
            else:
                found |= {("value", precondition.relation, obj) for obj in (*targets, ANY_OBJECT)}
    return [list(probe) for probe in sorted(found)]


def _classify(layer: KnowledgeLayer, scene: Scene, types: dict, facts: list, probes: list) -> dict:
    """One HermiT run: {object: [[probe, "holds"|"fails"], ...]}; SceneError if the knowledge is inconsistent."""
    import owlready2  # imported here: only a classification needs owlready2 and Java

    graph, node = _hermit_graph(layer, scene, types, facts)
    world = owlready2.World()
    with tempfile.TemporaryDirectory(prefix="afford-knowledge-") as folder:
        onto = _loaded(world, graph, Path(folder))
        aff = world.get_namespace(str(AFF))
        individuals = {obj: world[str(node[obj])] for obj in node}
        asked = []
        with onto:
            for index, probe in enumerate(probes):
                expression = _expression(world, aff, probe, individuals)
                yes = owlready2.types.new_class(f"probe_{index}", (owlready2.Thing,))
                yes.equivalent_to.append(expression)
                no = owlready2.types.new_class(f"probe_not_{index}", (owlready2.Thing,))
                no.equivalent_to.append(owlready2.Not(expression))
                asked.append((probe, yes, no))
            consistent = _reasoned(world)
        if not consistent:  # explained outside the ontology's block: the explanation makes worlds of its own
            raise SceneError(f"scene {scene.name!r}: the object knowledge contradicts itself or the ontology "
                             f"(HermiT finds it inconsistent): {_conflict(layer, scene, types, facts)}")
        return {obj: [[probe, HOLDS if isinstance(individual, yes) else FAILS] for probe, yes, no in asked
                      if isinstance(individual, yes) or isinstance(individual, no)]
                for obj, individual in individuals.items() if obj != ANY_OBJECT}


def _hermit_graph(layer: KnowledgeLayer, scene: Scene, types: dict, facts: list) -> tuple[Graph, dict]:
    """The knowledge module with the scene's objects as individuals (all different, the hand typed aff:Hand, one
    more for ANY_OBJECT), the categories ``types`` and the ``facts``; and the node of each object."""
    graph = Graph()
    graph.parse(data=layer.module, format="nt")
    node = {obj: URIRef(scene_namespace(scene.name)[obj]) for obj in scene.ids}
    for obj in scene.ids:
        graph.add((node[obj], RDF.type, OWL.NamedIndividual))
        graph.add((node[obj], RDF.type, AFF.SceneObject))
        graph.add((node[obj], AFF.objectId, Literal(obj)))
        for iri in types.get(obj, ()):
            graph.add((node[obj], RDF.type, URIRef(iri)))
    graph.add((node[scene.hand], RDF.type, AFF.Hand))
    node[ANY_OBJECT] = URIRef(scene_namespace(scene.name)["any-object/1"])  # ids have no '/': no object's IRI
    graph.add((node[ANY_OBJECT], RDF.type, OWL.NamedIndividual))
    graph.add((node[ANY_OBJECT], RDF.type, AFF.SceneObject))
    blanks = (BNode(f"fact{number}") for number in count())
    for subject, negated, relation, some, target in facts:
        _assert_fact(graph, blanks, node[subject], negated, URIRef(relation), some,
                     URIRef(target) if some else node[target])
    members = BNode()
    Collection(graph, members, list(node.values()))
    different = BNode()
    graph.add((different, RDF.type, OWL.AllDifferent))
    graph.add((different, OWL.distinctMembers, members))
    return graph, node


def _loaded(world, graph: Graph, folder: Path):
    """``graph`` loaded into the owlready2 ``world`` (through an RDF/XML file in ``folder``), as its ontology."""
    path = folder / "knowledge.owl"
    graph.serialize(path, format="xml")
    with redirect_stderr(io.StringIO()):
        return world.get_ontology(path.resolve().as_uri()).load()


def _reasoned(world) -> bool:
    """Run HermiT over ``world`` (its inferences kept there): False if it finds the world inconsistent."""
    import owlready2

    try:
        owlready2.sync_reasoner_hermit(world, infer_property_values=False, debug=0)
    except owlready2.OwlReadyInconsistentOntologyError:
        return False
    except FileNotFoundError:
        raise OntologyError("deciding object knowledge needs Java (HermiT), and no 'java' is on the PATH") from None
    return True


def _conflict(layer: KnowledgeLayer, scene: Scene, types: dict, facts: list) -> str:
    """The statements of an inconsistent scene's knowledge that clash, in words with their subjects: a minimal
    inconsistent subset (reasoner.conflicts, one HermiT run per test), or all subjects past the test budget."""
    import owlready2

    statements = [("is", obj, iri) for obj, iris in sorted(types.items()) for iri in iris]
    statements += [("fact", fact) for fact in facts]

    def consistent(subset: list) -> bool:
        kept_types: dict = {}
        for statement in subset:
            if statement[0] == "is":
                kept_types.setdefault(statement[1], []).append(statement[2])
        graph, _ = _hermit_graph(layer, scene, kept_types, [s[1] for s in subset if s[0] == "fact"])
        with tempfile.TemporaryDirectory(prefix="afford-knowledge-") as folder:
            world = owlready2.World()
            _loaded(world, graph, Path(folder))
            return _reasoned(world)

    try:
        found = minimal_conflict(statements, consistent, CONFLICT_TESTS, known_inconsistent=True)
    except OutOfTests:
        found = None
    if not found:  # past the budget (or the objects alone clash with the ontology): the subjects of everything
        stated = sorted({subject for subject, *_ in facts} | {obj for obj, iris in types.items() if iris})
        return f"it is stated about {', '.join(stated)}"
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


def knowledge_graph(kb: KnowledgeBase, scene: Scene, blank_prefix: str = "") -> Graph:
    """The object knowledge ``scene`` states, as RDF about its objects' IRIs (reasoner.scene.scene_namespace): each
    category an ``rdf:type`` of the ontology's class, each fact in the OWL form that
    reasoner.scene.knowledge_from_graph reads back (docs/knowledge.md, "Turtle"); blank nodes named in order, so that
    the same scene gives the same document (``blank_prefix`` before each name: the store keeps one per graph).
    SceneError for a name the ontology lacks, as :func:`scene_knowledge`."""
    layer = knowledge_layer(kb)
    types, facts, _ = _resolved(layer, scene, False)
    ns = scene_namespace(scene.name)
    graph = Graph()
    for obj in scene.ids:
        for iri in types.get(obj, ()):
            graph.add((ns[obj], RDF.type, URIRef(iri)))
    blanks = (BNode(f"{blank_prefix}knowledge{number}") for number in count())
    for subject, negated, relation, some, target in facts:
        _assert_fact(graph, blanks, ns[subject], negated, URIRef(relation), some,
                     URIRef(target) if some else ns[target])
    return graph


def _assert_fact(graph: Graph, blanks: Iterator[BNode], subject, negated: bool, relation, some: bool,
                 target) -> None:
    """One fact as OWL: an assertion, a someValuesFrom type, or their negations (docs/knowledge.md, Turtle); its
    blank nodes taken from ``blanks``."""
    if some:
        restriction = next(blanks)
        graph.add((restriction, RDF.type, OWL.Restriction))
        graph.add((restriction, OWL.onProperty, relation))
        graph.add((restriction, OWL.someValuesFrom, target))
        if negated:
            complement = next(blanks)
            graph.add((complement, RDF.type, OWL.Class))
            graph.add((complement, OWL.complementOf, restriction))
            restriction = complement
        graph.add((subject, RDF.type, restriction))
    elif negated:
        assertion = next(blanks)
        graph.add((assertion, RDF.type, OWL.NegativePropertyAssertion))
        graph.add((assertion, OWL.sourceIndividual, subject))
        graph.add((assertion, OWL.assertionProperty, relation))
        graph.add((assertion, OWL.targetIndividual, target))
    else:
        graph.add((subject, relation, target))


def _expression(world, aff, probe: list, individuals: dict):
    """The owlready2 class expression of a probe key."""
    kind = probe[0]
    if kind == "is":
        return world[probe[1]]
    relation = world[probe[1]]
    return relation.some(world[probe[2]]) if kind == "some" else relation.value(individuals[probe[2]])


def _cache_file(key: str) -> Path:
    return cache_root() / f"knowledge-{CACHE_VERSION}-{key[:32]}.json"
