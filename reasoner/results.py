"""What an analysis returns: for one main object, every action's verdicts (one per binding of its roles) with
their reasons and bound movement primitives, or counted per action (a summary), as frozen dataclasses, and their
JSON form (``afford analyze --json`` is :meth:`Analysis.to_dict`)."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Mapping, Sequence

from .model import PrimitiveStep, Transform
from .topology import Subgraph
from .vocabulary import DENIED, NEEDS_KNOWLEDGE, PERMITTED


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


_BOUND: dict[tuple[int, str | None], tuple[PrimitiveStep, BoundPrimitive]] = {}


def bound_primitives(steps: Sequence[PrimitiveStep], bindings: dict[str, str]) -> tuple[BoundPrimitive, ...]:
    """An action's primitive ``steps`` bound to the objects of ``bindings``. Each bound step is kept, since the
    same steps are bound to the same objects many times when every object of a scene is analysed (the values are
    immutable, so sharing them is safe)."""
    bound = []
    for step in steps:
        obj = bindings.get(step.role)
        kept = _BOUND.get((id(step), obj))
        if kept is None or kept[0] is not step:  # the identity check guards against a reused id()
            if len(_BOUND) > 100_000:
                _BOUND.clear()
            kept = _BOUND[(id(step), obj)] = (step, BoundPrimitive(step.index, step.name, step.role, obj,
                                                                   step.transform))
        bound.append(kept[1])
    return tuple(bound)


@dataclass(frozen=True)
class ActionVerdict:
    """The verdict on one action under one binding of its roles (roles that could not be bound are absent), the
    reasons of a denial (or of needing knowledge), the bound primitives of a permitted action, and the object
    knowledge that decided it: what held, in words (reasoner.object_knowledge; empty where none was stated)."""

    action: str
    label: str
    verdict: str
    bindings: dict[str, str]
    reasons: tuple[str, ...]
    primitives: tuple[BoundPrimitive, ...]
    knowledge: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        """The JSON form of ``afford analyze --json``'s entries (``knowledge`` only where some was used)."""
        data = {"action": self.action, "label": self.label, "verdict": self.verdict,
                "bindings": dict(self.bindings), "reasons": list(self.reasons),
                "primitives": [primitive.to_dict() for primitive in self.primitives]}
        if self.knowledge:
            data["knowledge"] = list(self.knowledge)
        return data


def summary_verdict(entries: Sequence[ActionVerdict]) -> str:
    """The verdict on an action over the verdicts of its bindings: permitted if any is, else needs_knowledge if
    any is, else denied (Table 2's cells)."""
    return summary_of_counts(Counter(entry.verdict for entry in entries))


def summary_of_counts(counts: Mapping[str, int]) -> str:
    """The verdict on an action from the number of its bindings with each verdict (see :func:`summary_verdict`)."""
    for verdict in (PERMITTED, NEEDS_KNOWLEDGE):
        if counts.get(verdict):
            return verdict
    return DENIED


@dataclass(frozen=True)
class PermittedBinding:
    """A binding under which an action is permitted, as a summary lists it: the roles' objects, the object knowledge
    that held (in words; empty where none decided it) and its place among the bindings judged (from 1, the order of
    an Analysis's entries)."""

    bindings: dict[str, str]
    knowledge: tuple[str, ...]
    index: int

    def to_dict(self) -> dict:
        """The JSON form: bindings, knowledge (only where some was used), index."""
        data = {"bindings": dict(self.bindings), "index": self.index}
        if self.knowledge:
            data["knowledge"] = list(self.knowledge)
        return data


@dataclass(frozen=True)
class ActionSummary:
    """The verdicts on one action over all the bindings of its roles, counted, not listed: the summary verdict, how
    many bindings were judged, how many are permitted and how many need knowledge, and each reason against the others
    with the number of bindings it holds for, in the order the reasons first come; the permitted bindings themselves
    when they were asked for (``permitted_bindings``: reasoner.analysis.summarise)."""

    action: str
    label: str
    verdict: str
    bindings: int
    permitted: int
    needs_knowledge: int
    denials: tuple[tuple[str, int], ...]
    permitted_bindings: tuple[PermittedBinding, ...] = ()

    def to_dict(self) -> dict:
        """The JSON form: action, label, verdict, the counts, the denials as {reason, bindings}, and the permitted
        bindings where they were listed."""
        data = {"action": self.action, "label": self.label, "verdict": self.verdict, "bindings": self.bindings,
                "permitted": self.permitted, "needs_knowledge": self.needs_knowledge,
                "denials": [{"reason": reason, "bindings": count} for reason, count in self.denials]}
        if self.permitted_bindings:
            data["permitted_bindings"] = [binding.to_dict() for binding in self.permitted_bindings]
        return data


def summarise_entries(entries: Sequence[ActionVerdict]) -> ActionSummary:
    """The summary of one action's entries (its verdicts, one per binding, as an Analysis lists them)."""
    denials: dict[str, int] = {}
    for entry in entries:
        for reason in dict.fromkeys(entry.reasons):
            denials[reason] = denials.get(reason, 0) + 1
    counts = Counter(entry.verdict for entry in entries)
    return ActionSummary(entries[0].action, entries[0].label, summary_of_counts(counts), len(entries),
                         counts[PERMITTED], counts[NEEDS_KNOWLEDGE], tuple(denials.items()))


@dataclass(frozen=True)
class AnalysisSummary:
    """The verdicts for one main object of one scene with the bindings of each action counted (an ActionSummary per
    action, in the knowledge base's order), with the main's support and subgraphs (Fig. 4)."""

    scene: str
    main: str
    support: str | None
    subgraphs: tuple[Subgraph, ...]
    actions: tuple[ActionSummary, ...]
    notes: tuple[str, ...] = ()

    def verdict(self, action: str) -> str:
        """The summary verdict on an action (Table 2's cell); raise KeyError for an action the analysis lacks."""
        for summary in self.actions:
            if summary.action == action:
                return summary.verdict
        raise KeyError(action)


@dataclass(frozen=True)
class Analysis:
    """All verdicts for one main object of one scene, with the main's support and subgraphs (Fig. 4)."""

    scene: str
    main: str
    support: str | None
    subgraphs: tuple[Subgraph, ...]
    actions: tuple[ActionVerdict, ...]
    notes: tuple[str, ...] = ()  # what the analysis assumed (labels taken as categories)

    @property
    def topology(self) -> tuple[int, ...]:
        """The topology type of each subgraph (one per touching neighbour other than the support; ``(1,)`` when
        the main touches only its support; empty when it rests on nothing)."""
        return tuple(subgraph.type for subgraph in self.subgraphs)

    def verdict(self, action: str) -> str:
        """The verdict on an action over all its bindings: permitted if any binding is, else needs_knowledge if
        any is, else denied. Raise KeyError for an action the analysis does not contain."""
        return summary_verdict(self.entries(action))

    def entries(self, action: str) -> tuple[ActionVerdict, ...]:
        """The entries (one per binding) of one action; raise KeyError for an action the analysis does not contain
        (every action it contains has one entry at least)."""
        found = tuple(entry for entry in self.actions if entry.action == action)
        if not found:
            raise KeyError(action)
        return found

    def to_dict(self, grounded: Sequence | None = None) -> dict:
        """The JSON form of ``afford analyze --json``; with ``grounded`` (one reasoner.grounding.GroundedEntry or
        None per entry, as ground_analysis returns them) each grounded entry gains ``grounded`` and
        ``grounding_error``."""
        actions = [entry.to_dict() for entry in self.actions]
        for entry, grounding in zip(actions, grounded or ()):
            if grounding is not None:
                entry["grounded"] = [step.to_dict() for step in grounding.steps]
                entry["grounding_error"] = grounding.error
        data = {"scene": self.scene, "main": self.main, "support": self.support, "topology": list(self.topology),
                "subgraphs": [{"neighbour": s.neighbour, "type": s.type} for s in self.subgraphs],
                "actions": actions}
        if self.notes:
            data["notes"] = list(self.notes)
        return data
