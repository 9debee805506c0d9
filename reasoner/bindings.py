"""How a role is bound to scene objects: the order in which an action's roles are bound, and the objects each
binding kind offers (the_hand, selected, enumerated, support_of, resting_on, created_by_action).

Two rules are the reasoner's own (docs/reasoning.md): a role taken from the selection, tried over the scene or
bound to the hand must be an object of its own, while roles derived through the support relation may share an
object (two objects on one table); and a failed binding is not tried further over the scene.
"""

from __future__ import annotations

from typing import Iterable

from .facts import SceneFacts
from .model import RoleBinding
from .vocabulary import BINDING_KINDS


def effective_kind(binding: RoleBinding, given: frozenset[str]) -> str:
    """The kind a binding acts as for a selection that gives the roles ``given``: a ``selected`` role that the
    selection does not give is tried over the scene (``enumerated``)."""
    return "enumerated" if binding.kind == "selected" and binding.role not in given else binding.kind


def binding_order(bindings: Iterable[RoleBinding], given: frozenset[str] = frozenset()) -> tuple[RoleBinding, ...]:
    """``bindings`` in the order they are bound: by the rank of their kind (BINDING_KINDS) and role, each after the
    role it derives from (aff:relativeTo). Raise ValueError naming a role when the derivations form a cycle or
    derive from a role that has no binding here."""
    waiting = sorted(bindings, key=lambda b: (BINDING_KINDS[effective_kind(b, given)], b.role))
    roles = {b.role for b in waiting}
    placed: list[RoleBinding] = []
    done: set[str] = set()
    while waiting:
        ready = next((b for b in waiting if b.relative_to is None or b.relative_to in done), None)
        if ready is None:
            stuck = next((b for b in waiting if b.relative_to not in roles), None)
            if stuck is not None:
                raise ValueError(f"role {stuck.role} derives from role {stuck.relative_to}, which has no binding")
            # every waiting role derives from another waiting one: follow the derivations until one repeats
            by_role, role, walk = {b.role: b for b in waiting}, waiting[0].role, []
            while role not in walk:
                walk.append(role)
                role = by_role[role].relative_to
            cycle = walk[walk.index(role):]
            raise ValueError(f"the bindings of its roles form a cycle: {' -> '.join(cycle + [cycle[0]])}")
        placed.append(ready)
        done.add(ready.role)
        waiting.remove(ready)
    return tuple(placed)


def derived_options(binding: RoleBinding, bindings: dict[str, str], facts: SceneFacts,
                    selection: dict[str, str], label: str) -> list[tuple[str | None, str | None]] | None:
    """The one object a binding that needs no search gives (the hand, the selection, a support, nothing for a role
    the action creates), with the failure it brings (None: none); None for a binding tried over the scene."""
    role, kind = binding.role, binding.kind
    if kind == "the_hand":
        return [(facts.hand, None)]
    if kind == "created_by_action":
        return [(None, None)]
    if kind == "selected" and role in selection:
        return [(selection[role], None)]
    if kind == "support_of":
        start = bindings.get(binding.relative_to)
        if start is None:  # the role it derives from is unbound; that failure is reported already
            return [(None, None)]
        support = facts.support.get(start)
        if support is None:
            return [(None, f"binding: the {words(binding.relative_to)} {start} rests on nothing, so {label} has no "
                           f"{words(role)} (the object the {words(binding.relative_to)} rests on)")]
        return [(support, None)]
    return None


def candidates(binding: RoleBinding, cells, bindings: dict[str, str], facts: SceneFacts) -> list[str]:
    """The objects that can fill a role tried over the scene (enumerated, resting_on, or selected without a
    selection), given the roles bound so far and the precondition ``cells`` (first, second, relation) that its
    binding makes checkable, sorted."""
    return sorted(candidate_set(binding, cells, bindings, facts))


def candidate_set(binding: RoleBinding, cells, bindings: dict[str, str], facts: SceneFacts) -> set[str]:
    """The :func:`candidates` as a set, unsorted."""
    return _filtered(*_pool(binding, cells, bindings, facts), bindings)


def counted(binding: RoleBinding, cells, bindings: dict[str, str], facts: SceneFacts) -> tuple[str | None, int]:
    """The first of the :func:`candidates` and how many there are, without listing them: what it costs grows with
    the neighbours of the bound objects, not with the scene."""
    pool, touch, apart = _pool(binding, cells, bindings, facts)
    if touch or pool is not facts.members:  # the candidates are among a few objects
        found = _filtered(pool, touch, apart, bindings)
        return (min(found) if found else None), len(found)
    excluded = pool.intersection(bindings.values()).union(*(pool & near for near in apart))
    count = len(pool) - len(excluded)
    # the first object (they are sorted) that is not excluded comes after at most len(excluded) others
    return (next(obj for obj in facts.objects if obj not in excluded) if count else None), count


def _filtered(pool: frozenset[str], touch: list[frozenset[str]], apart: list[frozenset[str]],
              bindings: dict[str, str]) -> set[str]:
    """The objects of ``pool`` in every neighbourhood of ``touch``, in none of ``apart``, and not bound already."""
    found = set(pool.intersection(*touch)) if touch else set(pool)
    for near in apart:
        found -= near
    found.difference_update(bindings.values())
    return found


def _pool(binding: RoleBinding, cells, bindings: dict[str, str],
          facts: SceneFacts) -> tuple[frozenset[str], list[frozenset[str]], list[frozenset[str]]]:
    """Where the candidates of a role tried over the scene come from (the objects resting on the role it derives
    from, or every object), and the neighbourhoods they must be in (cells T) and out of (cells N)."""
    if binding.kind == "resting_on":
        start = bindings.get(binding.relative_to)
        pool = frozenset(facts.resting_on.get(start, ())) if start is not None else frozenset()
        if not pool:  # nothing rests on it: no neighbourhood to read
            return pool, [], []
    else:
        pool = facts.members
    touch, apart = [], []
    for _, other, relation in _constraints(binding.role, cells, bindings):
        (touch if relation == "T" else apart).append(facts.touching(other))
    return pool, touch, apart


def wanted(binding: RoleBinding, cells, bindings: dict[str, str]) -> list[str]:
    """What the objects :func:`candidates` gives must be, in words."""
    if binding.kind == "resting_on":
        found = [f"an object resting on the {words(binding.relative_to)} {bindings.get(binding.relative_to)}"]
    else:
        found = ["another object than those already bound"]
    for role, other, relation in _constraints(binding.role, cells, bindings):
        found.append(f"{'touching' if relation == 'T' else 'not touching'} the {words(role)} {other}")
    return found


def _constraints(role: str, cells, bindings: dict[str, str]) -> list[tuple[str, str, str]]:
    """The bound roles and objects a role tried over the scene must touch (T) or not touch (N), per precondition
    cell: (role, object, relation)."""
    found = []
    for first, second, relation in cells:
        other_role = second if first == role else first
        other = bindings.get(other_role)
        if other is not None:  # unbound (or the role itself, in a row of the role with itself): no constraint here
            found.append((other_role, other, relation))
    return found


def words(role: str | None) -> str:
    """A role id as words: ``main_support`` is 'main support'."""
    return (role or "").replace("_", " ")
