"""Analysing a scene for a selected main object: every action of the knowledge base with its verdict, role
bindings, reasons and bound movement primitives, as plain dataclasses (and their JSON form)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from .errors import OntologyError, SceneError, SelectionError
from .facts import SceneFacts, Subgraph, read_facts
from .inputs import check_type
from .knowledge import KnowledgeBase
from .model import ActionDefinition, PrimitiveStep, Transform
from .rules import NEEDS_KNOWLEDGE, PERMITTED, evaluate
from .scene import Scene, scene_to_graph


@dataclass(frozen=True)
class BoundPrimitive:
    """A movement primitive of a permitted action with its object argument bound to a scene object."""

    index: int
    name: str
    role: str | None
    object: str | None
    transform: Transform | None

    @property
    def text(self) -> str:
        """The primitive as the paper writes it, e.g. ``move(cup, T[pre_contact])`` or ``grasp(cup)``."""
        target = self.object or self.role or ""
        return f"{self.name}({target}, T[{self.transform.name}])" if self.transform else f"{self.name}({target})"

    def to_dict(self) -> dict:
        """The JSON form: index, primitive, role, object, transform (name, direction, offset in metres), text."""
        transform = None
        if self.transform:
            transform = {"name": self.transform.name, "direction": self.transform.direction,
                         "offset": self.transform.offset}
        return {"index": self.index, "primitive": self.name, "role": self.role, "object": self.object,
                "transform": transform, "text": self.text}


@dataclass(frozen=True)
class ActionVerdict:
    """The verdict on one action under one binding of its roles."""

    action: str
    label: str
    verdict: str
    bindings: dict[str, str]
    reasons: tuple[str, ...]
    primitives: tuple[BoundPrimitive, ...]

    def to_dict(self) -> dict:
        """The JSON form of ``afford analyze --json``'s entries."""
        return {"action": self.action, "label": self.label, "verdict": self.verdict,
                "bindings": dict(self.bindings), "reasons": list(self.reasons),
                "primitives": [primitive.to_dict() for primitive in self.primitives]}


@dataclass(frozen=True)
class Analysis:
    """All verdicts for one main object of one scene, with the main's support and subgraphs (Fig. 4)."""

    scene: str
    main: str
    support: str | None
    subgraphs: tuple[Subgraph, ...]
    actions: tuple[ActionVerdict, ...]

    @property
    def topology(self) -> tuple[int, ...]:
        """The topology type of each subgraph (one per touching neighbour other than the support; ``(1,)`` when
        the main touches only its support; empty when it rests on nothing)."""
        return tuple(subgraph.type for subgraph in self.subgraphs)

    def verdict(self, action: str) -> str:
        """The verdict on an action over all its bindings: permitted if any binding is, else needs_knowledge if
        any is, else denied. Raise KeyError for an action the analysis does not contain."""
        verdicts = {entry.verdict for entry in self.entries(action)}
        for verdict in (PERMITTED, NEEDS_KNOWLEDGE):
            if verdict in verdicts:
                return verdict
        return "denied"

    def entries(self, action: str) -> tuple[ActionVerdict, ...]:
        """The entries (one per binding) of one action; raise KeyError for an action the analysis does not contain
        (every action it contains has one entry at least)."""
        found = tuple(entry for entry in self.actions if entry.action == action)
        if not found:
            raise KeyError(action)
        return found

    def to_dict(self) -> dict:
        """The JSON form of ``afford analyze --json``."""
        return {"scene": self.scene, "main": self.main, "support": self.support, "topology": list(self.topology),
                "subgraphs": [{"neighbour": s.neighbour, "type": s.type} for s in self.subgraphs],
                "actions": [entry.to_dict() for entry in self.actions]}


@lru_cache(maxsize=32)
def scene_facts(scene: Scene) -> SceneFacts:
    """The facts of a scene, read by the scene queries from its RDF graph (cached per scene)."""
    return read_facts(scene_to_graph(scene), scene.name)


def analyse(kb: KnowledgeBase, scene: Scene, main: str, primary: str | None = None,
            secondary: str | None = None) -> Analysis:
    """Judge every action of ``kb`` for ``main`` in ``scene``; ``primary`` and ``secondary`` fill those roles
    where an action takes them from the selection, and are tried over the scene where they are not given.
    Raise SelectionError for an object that is not in the scene or cannot play its role."""
    check_arguments(kb, scene)
    selection = check_selection(scene, main, primary, secondary)
    facts = scene_facts(scene)
    entries = []
    for action in kb.actions:
        for evaluation in evaluate(action, facts, selection):
            primitives = _bound(action, evaluation.bindings) if evaluation.verdict == PERMITTED else ()
            entries.append(ActionVerdict(action.id, action.label, evaluation.verdict, evaluation.bindings,
                                         evaluation.reasons, primitives))
    return Analysis(scene.name, main, facts.support.get(main), facts.topology.get(main, ()), tuple(entries))


_BOUND: dict[tuple[int, str | None], tuple[PrimitiveStep, BoundPrimitive]] = {}


def _bound(action: ActionDefinition, bindings: dict[str, str]) -> tuple[BoundPrimitive, ...]:
    """The action's primitive steps bound to the objects of ``bindings``. Each bound step is kept, since the same
    steps are bound to the same objects many times when every object of a scene is analysed (the values are
    immutable, so sharing them is safe)."""
    bound = []
    for step in action.steps:
        obj = bindings.get(step.role)
        kept = _BOUND.get((id(step), obj))
        if kept is None or kept[0] is not step:  # the identity check guards against a reused id()
            if len(_BOUND) > 100_000:
                _BOUND.clear()
            kept = _BOUND[(id(step), obj)] = (step, BoundPrimitive(step.index, step.name, step.role, obj,
                                                                   step.transform))
        bound.append(kept[1])
    return tuple(bound)


def analyse_all(kb: KnowledgeBase, scene: Scene) -> tuple[Analysis, ...]:
    """Analyse every object of the scene (the hand excepted) as main, with no primary or secondary given."""
    check_arguments(kb, scene)
    return tuple(analyse(kb, scene, main) for main in scene_facts(scene).objects)


def check_arguments(kb: KnowledgeBase, scene: Scene) -> None:
    """The public functions' check of their first arguments: OntologyError unless ``kb`` is a KnowledgeBase,
    SceneError unless ``scene`` is a Scene."""
    check_type(kb, KnowledgeBase, "the knowledge base", OntologyError, " (see reasoner.knowledge.load_knowledge_base)")
    check_type(scene, Scene, "the scene", SceneError, " (see reasoner.scene.read_scene)")


def check_selection(scene: Scene, main: str, primary: str | None, secondary: str | None) -> dict[str, str]:
    """The selection as {role: object id}; raise SelectionError naming an object the scene lacks or misuses."""
    selection = {"main": main}
    for role, obj in (("main", main), ("primary", primary), ("secondary", secondary)):
        if obj is None and role != "main":
            continue
        if not isinstance(obj, str) or obj not in scene.ids:
            raise SelectionError(f"{role} {obj!r} is not an object of scene {scene.name!r} "
                                 f"(objects: {', '.join(i for i in scene.ids if i != scene.hand)})")
        if obj == scene.hand:
            raise SelectionError(f"{role} {obj!r} is the robot's hand, which cannot be a {role} object")
        if role != "main" and obj == main:
            raise SelectionError(f"the {role} {obj!r} is the main object; choose another object")
        selection[role] = obj
    return selection
