"""The Python rules: judge an action for a selection by binding its roles to scene objects (reasoner.bindings),
checking its precondition (keyframe 0 of its event chain) and its permitted topologies (reasoner.topology), and
saying in words why it fails.

The rules know only the binding kinds of the ontology and the meaning of T, N and A; which action uses what comes
from the ontology.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, replace
from typing import Callable

from .bindings import binding_order, candidate_set, candidates, counted, derived_options, effective_kind, wanted, words
from .facts import SceneFacts
from .inputs import listed
from .model import ActionDefinition, RoleBinding
from .results import ActionSummary, ActionVerdict, PermittedBinding, bound_primitives, summary_of_counts
from .topology import topology_failures
from .vocabulary import DENIED, INDEPENDENT_KINDS, NEEDS_KNOWLEDGE, PERMITTED


@dataclass(frozen=True)
class Level:
    """One step of judging an action: the role ``binding`` bound at it, the pairs of roles that must then differ
    (``distinct``), the precondition cells (first role, second role, T or N) that become checkable once it is
    bound, whether its role is ``tried`` over the scene (its candidates pass those cells by construction), and how
    its candidates are grouped when bindings are counted (:func:`_grouping`)."""

    binding: RoleBinding
    distinct: tuple[tuple[str, str], ...]
    cells: tuple[tuple[str, str, str], ...]
    tried: bool
    grouping: str | None = None


_PLANS: dict[tuple[int, frozenset[str]], tuple[ActionDefinition, tuple[Level, ...]]] = {}


def plan(action: ActionDefinition, given: frozenset[str]) -> tuple[Level, ...]:
    """How to judge ``action`` for a selection that gives the roles ``given``: its roles in binding order, each
    with the checks its binding makes possible. Kept per action object (hashing a definition costs what it holds)."""
    kept = _PLANS.get((id(action), given))
    if kept is None or kept[0] is not action:  # the identity check guards against a reused id()
        if len(_PLANS) > 4096:
            _PLANS.clear()
        kept = _PLANS[id(action), given] = (action, _levels(action, given))
    return kept[1]


def _levels(action: ActionDefinition, given: frozenset[str]) -> tuple[Level, ...]:
    order = binding_order(action.bindings, given)
    independent = {b.role for b in action.bindings if b.kind in INDEPENDENT_KINDS}
    levels = []
    for index, binding in enumerate(order):
        role, before = binding.role, [b.role for b in order[:index]]
        distinct = tuple((other, role) for other in before if role in independent or other in independent)
        cells = tuple((row.first, row.second, row.precondition) for row in action.rows
                      if row.precondition != "A" and role in (row.first, row.second)
                      and {row.first, row.second} <= {role, *before})
        levels.append(Level(binding, distinct, cells, effective_kind(binding, given) in ("enumerated", "resting_on")))
    return tuple(replace(level, grouping=_grouping(levels, index) if level.tried and index < len(levels) - 1 else None)
                 for index, level in enumerate(levels))


def evaluate(action: ActionDefinition, facts: SceneFacts, selection: dict[str, str],
             knowledge=None) -> list[ActionVerdict]:
    """Every verdict on ``action`` for the selection (``main`` and optionally ``primary``, ``secondary``): one per
    binding of its tried roles, or a single denial when no object can fill one of them. ``knowledge`` (a
    reasoner.object_knowledge.SceneKnowledge, or None) decides the knowledge preconditions of an action that needs
    knowledge; without it, or without preconditions for the action, such an action needs knowledge."""
    results: list[ActionVerdict] = []

    def judged(bindings: dict[str, str], reasons: list[str], count: int) -> None:
        verdict, reasons, held = _judgement(action, bindings, reasons, knowledge)
        primitives = bound_primitives(action.steps, bindings) if verdict == PERMITTED else ()
        results.append(ActionVerdict(action.id, action.label, verdict, bindings.copy(), reasons, primitives, held))

    _descend(action, facts, selection, knowledge, judged, collapse=False)
    return results


def tally(action: ActionDefinition, facts: SceneFacts, selection: dict[str, str], knowledge=None,
          listing: bool = False) -> ActionSummary:
    """The verdicts :func:`evaluate` gives, counted: how many bindings each verdict has and how many each reason
    denies (reasons grouped as docs/reasoning.md, "Binding roles", says). The candidates of a role tried last are
    counted, not bound one by one, when they all fare alike (as they do unless object knowledge judges each
    binding). With ``listing``, the permitted bindings are listed too (an action that can be permitted is then judged
    binding by binding, as :func:`evaluate` does; the others are counted)."""
    verdicts = {PERMITTED: 0, DENIED: 0, NEEDS_KNOWLEDGE: 0}
    denials: dict[str, int] = {}
    permitted: list[PermittedBinding] = []

    def judged(bindings: dict[str, str], reasons: list[str], count: int) -> None:
        verdict, reasons, held = _judgement(action, bindings, reasons, knowledge)
        if listing and verdict == PERMITTED:  # judged one by one (count 1): see _descend
            permitted.append(PermittedBinding(bindings.copy(), held, sum(verdicts.values()) + 1))
        verdicts[verdict] += count
        for reason in dict.fromkeys(reasons):
            denials[reason] = denials.get(reason, 0) + count

    _descend(action, facts, selection, knowledge, judged, collapse=True, listing=listing)
    return ActionSummary(action.id, action.label, summary_of_counts(verdicts), sum(verdicts.values()),
                         verdicts[PERMITTED], verdicts[NEEDS_KNOWLEDGE], tuple(denials.items()), tuple(permitted))


def _descend(action: ActionDefinition, facts: SceneFacts, selection: dict[str, str], knowledge,
             judged: Callable[[dict[str, str], list[str], int], None], collapse: bool, listing: bool = False) -> None:
    """Bind the roles of ``action`` one after the other (see :func:`plan`), checking the precondition cells and the
    distinctness of two roles as soon as both are bound (so the work shared by many candidates is done once), and
    hand each binding with the reasons against it to ``judged`` (with ``count`` 1). With ``collapse``, bindings the
    verdict cannot tell apart come as one, with their number as ``count`` (object knowledge would judge each): the
    candidates of a role tried last (they pass their cells by construction), the candidates of a role whose
    later roles are all its support that rest on one support and fare alike against it (:func:`_alike`), and the
    candidates of a role whose one later role rests on it, counted from set sizes in two groups: those for which
    some object can fill the later role and those for which none can (:func:`_resting`: one denial, whose reason
    names the role rather than each object). With ``listing`` too, an action whose bindings can be permitted (no
    topology fails, no knowledge is needed) is not collapsed: every permitted binding comes on its own."""
    levels = plan(action, frozenset(selection))
    main, last = selection["main"], len(levels) - 1
    topology = topology_failures(action.label, action.topologies, main, facts.support.get(main),
                                 facts.subgraphs(main))
    collapse = (collapse and not (action.knowledge and knowledge is not None)
                and not (listing and not topology and not action.knowledge))
    bindings: dict[str, str] = {}  # the roles bound so far (an unbound role is absent)

    def descend(index: int, failures: list[str], weight: int) -> None:
        if index == len(levels):
            judged(bindings, failures + topology, weight)
            return
        level = levels[index]
        role = level.binding.role
        if collapse and level.tried and index == last and not failures:
            first, count = counted(level.binding, level.cells, bindings, facts)
            if count:
                bindings[role] = first
                judged(bindings, topology, weight * count)
                del bindings[role]
            else:
                judged(bindings, [_nobody(action, level, bindings)] + topology, weight)
            return
        grouped = collapse and level.grouping and not failures
        found = candidate_set(level.binding, level.cells, bindings, facts) if grouped else ()
        if found:  # the candidates in groups that fare alike, each judged with its first object
            later = levels[index + 1:]
            groups = (_alike(later, role, found, bindings, facts) if level.grouping == "support"
                      else _resting(action, later, role, found, bindings, facts))
            for obj, count, reasons in groups:
                bindings[role] = obj
                if reasons is None:
                    descend(index + 1, failures, weight * count)
                else:
                    judged(bindings, reasons + topology, weight * count)
            del bindings[role]
            return
        for obj, failure in _options(action, level, bindings, bool(failures), facts, selection):
            if obj is None:
                bindings.pop(role, None)
            else:
                bindings[role] = obj
            found = [failure] if failure else []
            if (level.distinct or level.cells) and not (obj is not None and level.tried):
                _check(action, level, bindings, facts, found)
            descend(index + 1, failures + found if found else failures, weight)
        bindings.pop(role, None)

    descend(0, [], 1)


def _grouping(levels: list[Level], index: int) -> str | None:
    """How the candidates of the role tried at ``index`` (not the last) fare alike: "support" when every later role
    is its support (support_of, relative to it), "rest" when the one later role rests on it (resting_on, relative to
    it), else None."""
    role, later = levels[index].binding.role, levels[index + 1:]
    if all(level.binding.kind == "support_of" and level.binding.relative_to == role for level in later):
        return "support"
    if len(later) == 1 and later[0].binding.kind == "resting_on" and later[0].binding.relative_to == role:
        return "rest"
    return None


#: A group of candidates that fare alike: its first object, how many it holds, and the reasons against them all
#: (None: the first object's bindings are judged, standing for them all).
Group = tuple[str, int, "list[str] | None"]


def _alike(later: tuple[Level, ...], role: str, found: set[str], bindings: dict[str, str],
           facts: SceneFacts) -> list[Group]:
    """The candidates of ``role`` (``found``, ``later`` being only its support) in groups whose bindings fare
    alike, sorted by their first objects: those resting on one support that pass the later cells against it, which
    are all that the later roles check of them (the other checks and any failure name only the support); and, when
    the later cells are all with ``role``, those whose support is no object bound so far, whatever it is (nothing
    can fail for them). A candidate judged on its own is a group of one."""
    relations = {relation for level in later for first, second, relation in level.cells if role in (first, second)}
    if len(relations) > 1:  # a candidate must both touch and not touch its support: none is grouped
        return sorted((obj, 1, None) for obj in found)
    supported = found.intersection(facts.support)
    if relations == {"T"}:
        supported &= facts.touching_their_support()
    elif relations == {"N"}:
        supported -= facts.touching_their_support()
    groups: list[Group] = [(obj, 1, None) for obj in found - supported]
    if all(role in (first, second) for level in later for first, second, _ in level.cells):
        on_bound = set().union(*(supported.intersection(facts.resting_on.get(obj, ())) for obj in bindings.values()))
        anywhere = supported - on_bound
        if anywhere:
            groups.append((_first(anywhere, facts), len(anywhere), None))
        supported = on_bound
    by_support: dict[str, list[str]] = {}
    for obj in supported:
        by_support.setdefault(facts.support[obj], []).append(obj)
    groups += [(min(members), len(members), None) for members in by_support.values()]
    return sorted(groups)


def _resting(action: ActionDefinition, later: tuple[Level, ...], role: str, found: set[str],
             bindings: dict[str, str], facts: SceneFacts) -> list[Group]:
    """The candidates of ``role`` (``found``), whose one later role rests on it, in at most two groups sorted by their
    first objects: those for which some object can fill the later role, permitted alike, and those for which none
    can, denied alike (the reason names the role, not each object: :func:`_nobody_for`). The objects that can fill
    the later role are counted from set sizes, from the scene's objects resting on each object
    (reasoner.facts.SceneFacts.resting_and_touching), where the other bound roles cannot make a difference: what it
    costs grows with the neighbours of the bound objects, not with the candidates."""
    level = later[0]
    own = {relation for first, second, relation in level.cells if role in (first, second)}
    others = [(first if second == level.binding.role else second, relation) for first, second, relation
              in level.cells if role not in (first, second)]
    bound_others = [(bindings[other], relation) for other, relation in others if other in bindings]
    if len(own) > 1 or any(relation == "T" for _, relation in bound_others):
        differ, some, total = found, set(), 0  # each candidate counted on its own
    else:
        resting = facts.resting_and_touching(next(iter(own), None))
        # the candidates for which a bound object (which no role repeats) or a neighbour of one rests on them
        touched = set(bindings.values()).union(*(facts.touching(obj) for obj, _ in bound_others))
        differ = found.intersection(facts.support[obj] for obj in touched if obj in facts.support)
        some = (found - differ).intersection(resting)
        total = sum(map(len, map(resting.__getitem__, some)))
    nobody = found - differ - some
    for obj in differ:
        bindings[role] = obj
        count = counted(level.binding, level.cells, bindings, facts)[1]
        if count:
            some.add(obj)
            total += count
        else:
            nobody.add(obj)
    groups: list[Group] = [(_first(some, facts), total, [])] if total else []
    if nobody:
        first = heapq.nsmallest(NAMED, nobody)
        groups.append((first[0], len(nobody), [_nobody_for(action, level, bindings, role, first, len(nobody))]))
    return sorted(groups)


def _first(objects: set[str], facts: SceneFacts) -> str:
    """The first of ``objects`` (of the scene) in sorted order: a large set's is found among the scene's objects,
    which are sorted (a few looked at, not every one of the set)."""
    if len(objects) < 32:
        return min(objects)
    return next(obj for obj in facts.objects if obj in objects)


#: An object's name in the text of a reason about every object of a group (taken out of it again).
_ANY = "\x00"
#: The objects of a group that a reason about them all names.
NAMED = 3


def _nobody_for(action: ActionDefinition, level: Level, bindings: dict[str, str], role: str, first: list[str],
                members: int) -> str:
    """Why no object can fill the role of ``level`` when ``role`` is any of ``members`` objects (``first``: the first
    NAMED of them, sorted): the reason :func:`_nobody` gives for one of them, and with two or more the role's object
    left out and the objects counted, e.g. "... an object resting on the container and touching the container ...
    (the container being any of 770 objects: a, b, c and 767 more)"."""
    bindings[role] = first[0] if members == 1 else _ANY
    text = _nobody(action, level, bindings)
    bindings[role] = first[0]
    if members == 1:
        return text
    return (f"{text.replace(' ' + _ANY, '')} (the {words(role)} being any of {members:,} objects: "
            f"{listed(first, members)})")


def _judgement(action: ActionDefinition, bindings: dict[str, str], reasons: list[str],
               knowledge=None) -> tuple[str, tuple[str, ...], tuple[str, ...]]:
    """The verdict on ``action`` under ``bindings`` given the touching layers' ``reasons`` against it, with the reasons
    it gives and the object knowledge that held: for an action that needs knowledge, a failing precondition denies
    it (its reason first), an unknown one leaves it needing knowledge (saying which fact is missing), and when all
    hold the touching layers decide (docs/knowledge.md)."""
    held: tuple[str, ...] = ()
    if action.knowledge:
        judged = None if knowledge is None else knowledge.judge(action.id, bindings)
        if judged is None:
            return NEEDS_KNOWLEDGE, (action.knowledge, *reasons), ()
        failing = [text for outcome, text in judged if outcome == "fails"]
        unknown = [text for outcome, text in judged if outcome == "unknown"]
        if failing:
            return DENIED, (*failing, *reasons), ()
        if unknown:
            return NEEDS_KNOWLEDGE, (action.knowledge, *unknown, *reasons), ()
        held = tuple(text for _, text in judged)
    if reasons:
        return DENIED, tuple(reasons), held
    return PERMITTED, (), held


def _check(action: ActionDefinition, level: Level, bindings: dict[str, str], facts: SceneFacts,
           failures: list[str]) -> None:
    """Append why the role bound at ``level`` breaks distinctness or a precondition cell."""
    for first, second in level.distinct:
        obj = bindings.get(first)
        if obj is not None and obj == bindings.get(second):
            failures.append(f"binding: the {words(first)} {obj} is also the {words(second)}; "
                            f"{action.label} needs them to be different objects")
    for first, second, relation in level.cells:
        a, b = bindings.get(first), bindings.get(second)
        if a is None or b is None or a == b:
            continue
        touch = b in facts.touching(a)
        if relation == "T" and not touch:
            failures.append(f"precondition: the {words(first)} {a} and the {words(second)} {b} must touch "
                            "(T), but they do not")
        elif relation == "N" and touch:
            failures.append(f"precondition: the {words(first)} {a} and the {words(second)} {b} must not "
                            "touch (N), but they do")


def _options(action: ActionDefinition, level: Level, bindings: dict[str, str], failed: bool, facts: SceneFacts,
             selection: dict[str, str]) -> list[tuple[str | None, str | None]]:
    """The objects the role of ``level`` can be bound to next, each with the failure it brings (None: none). A
    role tried over the scene is tried unless the binding has failed already (a failed binding offers nothing)."""
    binding = level.binding
    derived = derived_options(binding, bindings, facts, selection, action.label)
    if derived is not None:
        return derived
    if failed:
        return [(None, None)]
    found = candidates(binding, level.cells, bindings, facts)
    if not found:
        return [(None, _nobody(action, level, bindings))]
    return [(candidate, None) for candidate in found]


def _nobody(action: ActionDefinition, level: Level, bindings: dict[str, str]) -> str:
    """Why no object of the scene can fill the role tried at ``level``."""
    binding = level.binding
    return (f"binding: no object in the scene can be the {words(binding.role)} of {action.label}: it must be "
            + " and ".join(wanted(binding, level.cells, bindings)))
