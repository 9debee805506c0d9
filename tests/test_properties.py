"""Property tests over generated scenes: names and input order do not matter, an object that touches nothing
changes nothing it is not bound in, and nothing crashes."""

import random

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reasoner.analysis import analyse
from reasoner.errors import SelectionError
from reasoner.scene import SceneObject, make_scene

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@st.composite
def scenes(draw, min_objects=2, max_objects=7):
    """A random scene: object i rests on an earlier object or on nothing; a few extra touching pairs."""
    n = draw(st.integers(min_objects, max_objects))
    ids = [f"o{i}" for i in range(n)]
    on = {ids[0]: None}
    for i in range(1, n):
        on[ids[i]] = draw(st.one_of(st.none(), st.sampled_from(ids[:i])))
    pairs = draw(st.lists(st.tuples(st.sampled_from(ids), st.sampled_from(ids)), max_size=n))
    touching = sorted({tuple(sorted(p)) for p in pairs if p[0] != p[1]})
    return on, touching


def build(on, touching, order=None, rename=None):
    rename = rename or {key: key for key in on}
    keys = list(on) if order is None else order
    objects = [SceneObject(rename[k], on=rename[on[k]] if on[k] else None) for k in keys]
    return make_scene("generated", objects, [(rename[a], rename[b]) for a, b in touching])


def summary(analysis, rename=None):
    """The verdicts as a set of (action, verdict, bindings) with object ids mapped by ``rename``."""
    rename = rename or {}
    return {(entry.action, entry.verdict, tuple(sorted((r, rename.get(o, o)) for r, o in entry.bindings.items())))
            for entry in analysis.actions}


@SETTINGS
@given(scene=scenes(), seed=st.integers(0, 10_000))
def test_verdicts_do_not_depend_on_object_names(kb, scene, seed):
    on, touching = scene
    names = [f"x{i}_{seed}" for i in range(len(on))]
    random.Random(seed).shuffle(names)
    rename = dict(zip(on, names))
    original, renamed = build(on, touching), build(on, touching, rename=rename)
    for main in on:
        assert summary(analyse(kb, original, main), rename) == summary(analyse(kb, renamed, rename[main]))


@SETTINGS
@given(scene=scenes(), seed=st.integers(0, 10_000))
def test_verdicts_do_not_depend_on_input_order(kb, scene, seed):
    on, touching = scene
    order = list(on)
    random.Random(seed).shuffle(order)
    shuffled_pairs = [(b, a) if i % 2 else (a, b) for i, (a, b) in enumerate(reversed(touching))]
    original, shuffled = build(on, touching), build(on, shuffled_pairs, order=order)
    for main in on:
        assert analyse(kb, original, main).to_dict() == analyse(kb, shuffled, main).to_dict()


@SETTINGS
@given(scene=scenes())
def test_an_object_touching_nothing_changes_no_verdict_it_is_not_bound_in(kb, scene):
    on, touching = scene
    original = build(on, touching)
    extended = build({**on, "loner": None}, touching)
    for main in on:
        before, after = analyse(kb, original, main), analyse(kb, extended, main)
        for action in kb.actions:
            new_entries = after.entries(action.id)
            if any("loner" in entry.bindings.values() for entry in new_entries):
                continue
            assert [e.to_dict() for e in new_entries] == [e.to_dict() for e in before.entries(action.id)]


@SETTINGS
@given(scene=scenes(min_objects=1), picks=st.lists(st.integers(0, 10), min_size=3, max_size=3))
def test_nothing_crashes(kb, scene, picks):
    on, touching = scene
    built = build(on, touching)
    ids = list(on)
    main = ids[picks[0] % len(ids)]
    primary = ids[picks[1] % len(ids)] if picks[1] % 3 else None
    secondary = ids[picks[2] % len(ids)] if picks[2] % 3 else None
    try:
        analysis = analyse(kb, built, main, primary, secondary)
    except SelectionError:
        assert main in (primary, secondary)
        return
    assert {entry.action for entry in analysis.actions} == {action.id for action in kb.actions}
    for entry in analysis.actions:
        assert entry.verdict in ("permitted", "denied", "needs_knowledge")
        assert entry.verdict == "permitted" or entry.reasons
