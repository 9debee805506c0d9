"""Analysing a scene for a selected main object: every action of the knowledge base judged by the rules
(reasoner.rules), returned as the frozen dataclasses of reasoner.results."""

from __future__ import annotations

from functools import lru_cache
from typing import Iterator

from .errors import OntologyError, SceneError, SelectionError
from .facts import SceneFacts, read_facts
from .inputs import check_type, listed, shown
from .knowledge import KnowledgeBase
from .object_knowledge import has_knowledge, scene_knowledge
from .query_plans import PLAN_TERMS
from .results import ActionVerdict, Analysis, AnalysisSummary, BoundPrimitive  # noqa: F401  (their public home too)
from .rules import evaluate, tally
from .scene import Scene, check_scene, scene_statements


@lru_cache(maxsize=32)
def scene_facts(scene: Scene) -> SceneFacts:
    """The facts of a scene, read by the scene queries, compiled into plans, from its triples (cached per scene;
    docs/reasoning.md, "Speed")."""
    return read_facts(scene_statements(scene, PLAN_TERMS), scene.name)


def analyse(kb: KnowledgeBase, scene: Scene, main: str, primary: str | None = None,
            secondary: str | None = None, *, categories_from_labels: bool = False) -> Analysis:
    """Judge every action of ``kb`` for ``main`` in ``scene``; ``primary`` and ``secondary`` fill those roles
    where an action takes them from the selection, and are tried over the scene where they are not given.
    Raise SelectionError for an object that is not in the scene or cannot play its role.

    Object knowledge the scene states (categories, facts) decides the actions that need it
    (reasoner.object_knowledge: HermiT, cached); ``categories_from_labels`` also takes an object's label as its
    category where it is a category's label, and the analysis's notes say so. SceneError for knowledge the
    ontology cannot read or finds inconsistent."""
    facts, selection, knowledge = _prepared(kb, scene, main, primary, secondary, categories_from_labels)
    entries = tuple(entry for action in kb.actions for entry in evaluate(action, facts, selection, knowledge))
    return Analysis(scene.name, main, facts.support.get(main), facts.subgraphs(main) or (), entries,
                    () if knowledge is None else knowledge.notes)


def summarise(kb: KnowledgeBase, scene: Scene, main: str, primary: str | None = None,
              secondary: str | None = None, *, categories_from_labels: bool = False,
              list_permitted: bool = False) -> AnalysisSummary:
    """What :func:`analyse` decides, with the bindings of each action counted rather than listed (reasoner.rules.tally:
    the roles tried over the scene are not bound one by one where their candidates fare alike; some reasons grouped,
    docs/reasoning.md); with ``list_permitted``, each action's permitted bindings listed too (its
    ``permitted_bindings``). The same arguments and errors as :func:`analyse`."""
    facts, selection, knowledge = _prepared(kb, scene, main, primary, secondary, categories_from_labels)
    summaries = tuple(tally(action, facts, selection, knowledge, list_permitted) for action in kb.actions)
    return AnalysisSummary(scene.name, main, facts.support.get(main), facts.subgraphs(main) or (), summaries,
                           () if knowledge is None else knowledge.notes)


def _prepared(kb: KnowledgeBase, scene: Scene, main: str, primary: str | None, secondary: str | None,
              categories_from_labels: bool) -> tuple[SceneFacts, dict[str, str], object]:
    """The arguments checked, and the scene's facts, the selection by role and the scene's object knowledge (None
    when it states none and labels are not taken as categories)."""
    check_arguments(kb, scene)
    selection = check_selection(scene, main, primary, secondary)
    knowledge = None
    if categories_from_labels or has_knowledge(scene):
        knowledge = scene_knowledge(kb, scene, categories_from_labels)
    return scene_facts(scene), selection, knowledge


def analyse_all(kb: KnowledgeBase, scene: Scene, *, summarised: bool = False, categories_from_labels: bool = False,
                list_permitted: bool = False) -> Iterator[Analysis] | Iterator[AnalysisSummary]:
    """Analyse every object of the scene (the hand excepted) as main, with no primary or secondary given, one main
    after the other as the result is iterated; with ``summarised``, each as :func:`summarise` does (with
    ``list_permitted`` too, the permitted bindings listed). The arguments are checked at the call."""
    check_arguments(kb, scene)
    if summarised:
        return (summarise(kb, scene, main, categories_from_labels=categories_from_labels,
                          list_permitted=list_permitted) for main in scene_facts(scene).objects)
    return (analyse(kb, scene, main, categories_from_labels=categories_from_labels)
            for main in scene_facts(scene).objects)


def check_arguments(kb: KnowledgeBase, scene: Scene) -> None:
    """The public functions' check of their first arguments: OntologyError unless ``kb`` is a KnowledgeBase,
    SceneError unless ``scene`` is a Scene."""
    check_type(kb, KnowledgeBase, "the knowledge base", OntologyError, " (see reasoner.knowledge.load_knowledge_base)")
    check_type(scene, Scene, "the scene", SceneError, " (see reasoner.scene.read_scene)")
    check_scene(scene)  # a Scene(...) built directly has skipped make_scene's checks


def check_selection(scene: Scene, main: str, primary: str | None, secondary: str | None) -> dict[str, str]:
    """The selection as {role: object id}; raise SelectionError naming an object the scene lacks or misuses."""
    selection = {"main": main}
    for role, obj in (("main", main), ("primary", primary), ("secondary", secondary)):
        if obj is None and role != "main":
            continue
        if not isinstance(obj, str) or not scene.has_object(obj):
            named = repr(shown(obj)) if isinstance(obj, str) else shown(repr(obj))
            raise SelectionError(f"{role} {named} is not an object of scene {shown(scene.name)!r} "
                                 f"(objects: {_objects(scene)})")
        if obj == scene.hand:
            raise SelectionError(f"{role} {obj!r} is the robot's hand, which cannot be a {role} object")
        if role != "main" and obj == main:
            raise SelectionError(f"the {role} {obj!r} is the main object; choose another object")
        selection[role] = obj
    return selection


#: Most object ids a message lists.
LISTED = 10


def _objects(scene: Scene) -> str:
    """The objects of a scene, the hand left out, as a message lists them: the first LISTED, then how many more."""
    ids = [i for i in scene.ids if i != scene.hand]
    return listed(ids[:LISTED], len(ids))

