"""Perception on tabletops nobody tuned it to: seeded random layouts from the simulation's generator
(sim.world.layouts), each rendered by the simulated Kinect from several robot-like views, perceived, and scored
against the simulator's truth (sim.perception_truth).

    python benchmarks/bench_perception_generalisation.py [--layouts 100] [--first 0] [--views 2] [--out out/generalisation]

Prints the share of objects found (voxel IoU at least 0.8) by kind of object, touching precision and recall,
support accuracy, the share of frames whose whole scene graph is right, the failures by kind, and the time per
frame; writes pictures of the worst frames (segments and touching graph) into --out. Issue 12's bars: objects found
in at least 95 % of frames, touching precision and recall at least 0.95, supports at least 0.98.

With two views or more, each layout's views are also fused (geometry.perception.fusion.perceive_views) and the
same figures are printed for one view and for the fused views side by side (the fused IoU over the pixels of all
views), with the hidden contacts: the true touching pairs that some view misses, and the share of them the fused
graph recovers (issue 12's bar: 90 %).
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sim.world import build_world, contact_graph, physics_client, random_layout, settle  # noqa: E402  (pybullet first)
from sim.camera import camera_pose, render_frame  # noqa: E402
from sim.perception_truth import camera_points, score_frame, score_views, view_around  # noqa: E402
from geometry.perception.fusion import View, perceive_views  # noqa: E402
from geometry.perception.pipeline import perceive  # noqa: E402


def frames(seed: int, views: int):
    """The truth and the rendered frames of layout ``seed`` from ``views`` random robot-like views (distance 0.8 to
    1.6 m, elevation 30 to 70 degrees, from the robot's side of the table, seeded)."""
    rng = np.random.default_rng(10_000 + seed)
    layout = random_layout(seed, objects=int(rng.integers(3, 9)))
    with physics_client() as client:
        bodies = build_world(client, layout.scene)
        settle(client, bodies.values())
        truth = contact_graph(client, bodies, layout.scene.name)
        shots = []
        for view in range(views):
            camera = view_around((0.0, 0.0, 0.05), rng.uniform(0.8, 1.6), rng.uniform(30, 70),
                                 180 + rng.uniform(-60, 60))
            shots.append(render_frame(client, camera_pose(camera), bodies, seed=seed * 10 + view))
    return layout, truth, shots


def perceived(frame):
    """``frame`` (sim.camera.Frame) perceived with the simulator's labels naming the objects."""
    view = view_of(frame)
    return perceive(view.points, view.colors, view.pose, view.labels, view.label_names)


def view_of(frame, name: str = "view") -> View:
    """``frame`` (sim.camera.Frame) as a view to fuse, with the simulator's labels naming the objects."""
    return View(camera_points(frame), frame.pose, frame.colour.reshape(-1, 3).astype(float), frame.labels.reshape(-1),
                dict(enumerate(frame.names)), frame.depth.shape, name)


def fused(shots):
    """The views ``shots`` (sim.camera.Frame values of one world) fused into one scene graph."""
    return perceive_views([view_of(frame, f"view {index}") for index, frame in enumerate(shots)])


def kind(object_id: str) -> str:
    """The kind of a generated object from its id (box_3 is a box)."""
    return re.sub(r"_\d+$", "", object_id)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--layouts", type=int, default=100)
    parser.add_argument("--first", type=int, default=0, help="the first layout's seed (layouts --first, --first + 1 ...)")
    parser.add_argument("--views", type=int, default=2)
    parser.add_argument("--out", default=str(ROOT / "out" / "generalisation"))
    parser.add_argument("--worst", type=int, default=5, help="pictures of this many worst frames")
    args = parser.parse_args()
    scores, fused_scores, hidden, worst, joining = [], [], [], [], []
    started = time.perf_counter()
    for seed in range(args.first, args.first + args.layouts):
        _, truth, shots = frames(seed, args.views)
        fusion = fused(shots) if len(shots) > 1 else None
        layout_scores = []
        for view, frame in enumerate(shots):
            result = perceived(frame) if fusion is None else fusion.views[view]
            layout_scores.append(score_frame(f"layout {seed} view {view}", truth, frame, result))
            worst.append((layout_scores[-1], frame, result))  # only the worst few frames are kept, for their pictures
            worst = sorted(worst, key=lambda kept: _badness(kept[0]), reverse=True)[:args.worst]
        scores += layout_scores
        if fusion is not None:
            fused_scores.append(score_views(f"layout {seed} fused", truth, shots, fusion))
            hidden += hidden_contacts(layout_scores, fused_scores[-1])
            joining.append(fusion.timings["objects"] + fusion.timings["contacts"])
    report(scores, time.perf_counter() - started)
    if fused_scores:
        compare(scores, fused_scores, hidden)
        print(f"fusing (matching, joining, touching and support) after the views: {np.median(joining):.3f} s median "
              f"per layout, {max(joining):.3f} s at most")
    pictures(worst, Path(args.out))


def hidden_contacts(view_scores, fused_score) -> list[tuple[str, bool, bool]]:
    """The true touching pairs of one layout that some view misses (``view_scores``: FrameScore per view), each
    with whether another view finds it (a contact hidden from one view) and whether the fused graph
    (``fused_score``) has it."""
    missed = set().union(*(score.true_touching - score.perceived_touching for score in view_scores))
    return [(f"{fused_score.name}: {'-'.join(pair)}",
             any(pair in score.perceived_touching for score in view_scores), pair in fused_score.perceived_touching)
            for pair in sorted(missed)]


def figures(scores) -> dict[str, float]:
    """Objects found, frames with every object found, touching precision and recall, supports right and frames
    wholly right of ``scores`` (FrameScore values)."""
    said = sum(len(s.perceived_touching) for s in scores)
    hits = sum(s.touching_hits for s in scores)
    return {"objects found (IoU >= 0.8)": np.mean([v >= 0.8 for s in scores for v in s.iou.values()]),
            "frames with every object found": np.mean([all(v >= 0.8 for v in s.iou.values()) for s in scores]),
            "median IoU": np.median([v for s in scores for v in s.iou.values()]),
            "touching precision": hits / max(1, said),
            "touching recall": hits / max(1, sum(len(s.true_touching) for s in scores)),
            "supports right": sum(s.supports_right for s in scores) / max(1, sum(len(s.true_support) for s in scores)),
            "scene graph wholly right": np.mean([s.correct for s in scores])}


def compare(scores, fused_scores, hidden) -> None:
    """Print the figures of one view (``scores``, every frame) beside those of the fused views (``fused_scores``,
    one per layout) and the hidden contacts recovered (``hidden``: (pair, recovered) values)."""
    one, many = figures(scores), figures(fused_scores)
    print(f"\none view ({len(scores)} frames) against the views fused ({len(fused_scores)} layouts):")
    for name in one:
        print(f"  {name:<32} {one[name]:7.3f}  {many[name]:7.3f}")
    seen = [found for _, other_view, found in hidden if other_view]
    unseen = [found for _, other_view, found in hidden if not other_view]
    print(f"contacts hidden from one view (a true pair one view misses and another finds): {len(seen)}, recovered "
          f"by the fused views {sum(seen)} ({sum(seen) / max(1, len(seen)):.1%}; bar 90 %)")
    print(f"true pairs every view misses: {len(unseen)}, found by the fused views {sum(unseen)}")
    failures = Counter(kind for s in fused_scores for kind, _ in s.failures)
    print("fused failures by kind: " + ", ".join(f"{name} {count}" for name, count in failures.most_common()))
    for pair, other_view, found in hidden:
        if other_view and not found:
            print(f"  hidden contact not recovered: {pair}")
    for score in fused_scores:
        print(f"  {score.name}: {'; '.join(f'{k} {w}' for k, w in score.failures) or 'right'}")


def _badness(score) -> tuple:
    return (len(score.failures), -min(score.iou.values(), default=1.0))


def report(scores, seconds: float) -> None:
    """Print the figures of ``scores`` (FrameScore values)."""
    by_kind = defaultdict(list)
    for score in scores:
        for obj, value in score.iou.items():
            by_kind[kind(obj)].append(value)
    print(f"{len(scores)} frames, {sum(len(s.iou) for s in scores)} objects, {seconds:.0f} s "
          f"({seconds / max(1, len(scores)):.2f} s per frame, perception {np.median([s.seconds for s in scores]):.2f}"
          " s median)")
    print("\nobjects found (voxel IoU >= 0.8) by kind:")
    for name, values in sorted(by_kind.items()):
        values = np.array(values)
        print(f"  {name:<16} {np.mean(values >= 0.8):6.1%} of {len(values):4d}   median IoU {np.median(values):.3f}")
    found = np.mean([v >= 0.8 for s in scores for v in s.iou.values()])
    frames_found = np.mean([all(v >= 0.8 for v in s.iou.values()) for s in scores])
    true = sum(len(s.true_touching) for s in scores)
    said = sum(len(s.perceived_touching) for s in scores)
    hits = sum(s.touching_hits for s in scores)
    supports = sum(len(s.true_support) for s in scores)
    right = sum(s.supports_right for s in scores)
    print(f"\nobjects found: {found:.1%}; frames with every object found: {frames_found:.1%} (bar 95 %)")
    print(f"touching precision {hits / max(1, said):.3f}, recall {hits / max(1, true):.3f} (bar 0.95); "
          f"supports right {right / max(1, supports):.3f} (bar 0.98)")
    print(f"frames whose whole scene graph is right: {np.mean([s.correct for s in scores]):.1%}")
    failures = Counter(kind for s in scores for kind, _ in s.failures)
    print("\nfailures by kind:")
    for name, count in failures.most_common():
        print(f"  {name:<18} {count}")


def pictures(worst, out: Path) -> None:
    """Write the segments picture of each of the ``worst`` frames (score, frame, perception) into ``out``."""
    from geometry.io.frames import Observation
    from geometry.perception.plot import plot_scene

    out.mkdir(parents=True, exist_ok=True)
    for score, frame, result in worst:
        if not score.failures:
            continue
        observation = Observation(points=np.zeros((frame.depth.size, 3)), shape=frame.depth.shape)
        path = out / (score.name.replace(" ", "_") + ".png")
        plot_scene(result, observation, path)
        print(f"{path}: {'; '.join(f'{k} {w}' for k, w in score.failures)}")


if __name__ == "__main__":
    main()
