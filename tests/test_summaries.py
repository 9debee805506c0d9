"""Analyses with the bindings of each action counted (reasoner.analysis.summarise, analyse_all(summarised=True)):
they count what the listed entries hold, on scenes with and without a selection and with object knowledge, and
analyse_all hands out one main at a time."""

import dataclasses
import random
import re
from collections.abc import Iterator
from itertools import groupby

import pytest

from conftest import SCENES, build_scene
from reasoner.analysis import analyse, analyse_all, summarise
from reasoner.object_knowledge import has_knowledge
from reasoner.results import AnalysisSummary, summarise_entries
from reasoner.scene import read_scene


# a reason that no object can fill a role resting on a role tried over the scene, naming that role's object
NOBODY_RESTING = re.compile(r"^binding: no object in the scene can be the .+? of .+?: it must be an object resting "
                            r"on the (?P<role>.+?) (?P<object>[^ ]+)(?= and |$)")


def _counted_from_entries(kb, scene, analysis):
    """What a summary says, made from the listed entries as docs/reasoning.md says a summary groups them: the reasons
    that no object rests on a tried role's object as one reason naming the role, when they are two or more, but in an
    action that the scene's object knowledge judges binding by binding."""
    summaries = (summarise_entries(list(group)) for _, group in groupby(analysis.actions, key=lambda e: e.action))
    return tuple(summary if kb.action(summary.action).knowledge and has_knowledge(scene) else _grouped(summary)
                 for summary in summaries)


def _grouped(summary):
    groups: dict[str, list] = {}  # the reason with the object left out -> the reasons it stands for, in order
    for reason, count in summary.denials:
        groups.setdefault(_key(reason), []).append((reason, count))
    denials = []
    for key, members in groups.items():
        if len(members) == 1:
            denials.append(members[0])
            continue
        found = [NOBODY_RESTING.match(reason) for reason, _ in members]
        objects = sorted(match["object"] for match in found)
        more = f" and {len(objects) - 3:,} more" if len(objects) > 3 else ""
        denials.append((f"{key} (the {found[0]['role']} being any of {len(objects):,} objects: "
                        f"{', '.join(objects[:3])}{more})", sum(count for _, count in members)))
    return dataclasses.replace(summary, denials=tuple(denials))


def _key(reason):
    """A reason with the object of the tried role left out, when it is a reason of NOBODY_RESTING."""
    found = NOBODY_RESTING.match(reason)
    return reason if found is None else reason.replace(f"the {found['role']} {found['object']}", f"the {found['role']}")


@pytest.mark.parametrize("name", ["scene1.json", "scene2.json", "scene3.json", "knowledge/kitchen.json"])
def test_a_summary_counts_what_the_entries_list(kb, name):
    scene = read_scene(SCENES / name)
    for main in scene.ids:
        if main == scene.hand:
            continue
        summary = summarise(kb, scene, main)
        assert summary.actions == _counted_from_entries(kb, scene, analyse(kb, scene, main)), main
        assert [s.action for s in summary.actions] == [a.id for a in kb.actions]


@pytest.mark.parametrize("seed", range(6))
def test_a_summary_counts_what_the_entries_list_on_stacks(kb, seed):
    # many objects on one support (counted once per support), objects on the main, a second object on nothing, and
    # side contacts with supports: every case in which the candidates of a role fare alike or not
    rng = random.Random(seed)
    on = {"table": None, "shelf": None}
    for i in range(1, 30):
        on[f"o{i}"] = rng.choice(["table", "table", "shelf"] + [f"o{j}" for j in range(1, i)][-4:])
    touching = {tuple(sorted(rng.sample(sorted(on), 2))) for _ in range(25)}
    scene = build_scene(on, sorted(touching))
    for main in sorted(on):
        assert summarise(kb, scene, main).actions == _counted_from_entries(kb, scene, analyse(kb, scene, main)), main


def test_a_summary_with_a_selection_counts_alike(kb, paper_scenes):
    scene = paper_scenes["scene2.json"]
    summary = summarise(kb, scene, "apple", "yellow_pedestal", "blue_plate")
    assert summary.actions == _counted_from_entries(kb, scene, analyse(kb, scene, "apple", "yellow_pedestal", "blue_plate"))


def test_the_counts_of_a_small_scene(kb):
    scene = build_scene({"table": None, "a": "table", "b": "table", "c": "table", "d": "table"},
                        [("a", "b"), ("a", "c")])
    summary = summarise(kb, scene, "a")
    by_action = {s.action: s for s in summary.actions}
    # push apart: the primary must touch the main: b or c, both also on the table (topology 2): both permitted
    assert (by_action["push_apart"].bindings, by_action["push_apart"].permitted) == (2, 2)
    # pick and place: the secondary must not touch the main a: only d; but a touches b and c (topology 2, permitted)
    assert (by_action["pick_and_place"].bindings, by_action["pick_and_place"].permitted) == (1, 1)
    # cut permits topology 1 only: its one binding is denied for each of the two neighbours
    cut = by_action["cut"]
    assert (cut.verdict, cut.bindings, cut.permitted, len(cut.denials)) == ("denied", 1, 0, 2)
    assert all(count == 1 for _, count in cut.denials)


def test_a_summary_gives_one_reason_for_the_candidates_no_object_rests_on(kb):
    # pipetting tries its container over the scene; its load must rest on the container, touch it and not touch the
    # main m: the box has one (l2; l1 touches m), nothing rests on l1, l2 and x
    scene = build_scene({"table": None, "m": "table", "box": "table", "l1": "box", "l2": "box", "x": "table"},
                        [("m", "l1")])
    pipetting = next(s for s in summarise(kb, scene, "m").actions if s.action == "pipetting")
    assert pipetting.bindings == 4  # (box, l2) and the three containers without a load
    nobody = ("binding: no object in the scene can be the load of pipetting: it must be an object resting on the "
              "container and touching the container and not touching the main m (the container being any of 3 "
              "objects: l1, l2, x)")
    assert dict(pipetting.denials)[nobody] == 3
    assert not any("container l1" in reason or "container x" in reason for reason, _ in pipetting.denials)


def test_analyse_all_hands_out_one_main_at_a_time(kb, paper_scenes):
    scene = paper_scenes["scene1.json"]
    analyses = analyse_all(kb, scene)
    assert isinstance(analyses, Iterator)
    first = next(analyses)
    assert first.actions == analyse(kb, scene, first.main).actions
    summaries = list(analyse_all(kb, scene, summarised=True))
    assert all(isinstance(summary, AnalysisSummary) for summary in summaries)
    assert [s.main for s in summaries] == [first.main] + [a.main for a in analyses]
    assert summaries == [summarise(kb, scene, s.main) for s in summaries]


@pytest.mark.parametrize("name", ["scene1.json", "scene2.json", "knowledge/kitchen.json"])
def test_a_summary_lists_the_permitted_bindings_when_asked(kb, name):
    scene = read_scene(SCENES / name)
    for main in scene.ids:
        if main == scene.hand:
            continue
        listed, counted = summarise(kb, scene, main, list_permitted=True), summarise(kb, scene, main)
        analysis = analyse(kb, scene, main)
        for summary, plain in zip(listed.actions, counted.actions):
            expected = [(entry.bindings, entry.knowledge, index) for index, entry in
                        enumerate(analysis.entries(summary.action), 1) if entry.verdict == "permitted"]
            assert [(b.bindings, b.knowledge, b.index) for b in summary.permitted_bindings] == expected, main
            assert not plain.permitted_bindings
            assert (summary.verdict, summary.bindings, summary.permitted, summary.needs_knowledge) == (
                plain.verdict, plain.bindings, plain.permitted, plain.needs_knowledge)
            assert sum(count for _, count in summary.denials) == sum(count for _, count in plain.denials)
