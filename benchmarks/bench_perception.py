"""Perception on one 640 x 480 frame (synthetic, seeded): segmentation plus graph, target under 150 ms (issue 12).

Prints the time of each stage (best of a few runs) and the ratio of the total to the target, for the known scene
'apart' (3 objects) and for grids of 12, 24 and 40 boxes on the table (the objects found beside the boxes there).
With ``--robustness`` it also runs the pipeline on the noise-free render and ten draws of 2 mm depth noise
(seeds 0 to 9) of every known scene from three camera poses, and prints how many frames give every object as one
segment (IoU >= 0.9) with the true touching graph and supports (baseline: every frame).
Run: .venv/bin/python benchmarks/bench_perception.py [--robustness]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from geometry.perception.pipeline import perceive, scene_graph
from geometry.synthetic.raycast import Box, Camera, known_scenes, look_at, render

TARGET = 0.150  # seconds, from issue 12 (issue 4 asked for 1 s)
GRIDS = (12, 24, 40)  # boxes on the table
RUNS = 5
#: Camera poses of the robustness sweep (camera-to-world): the default, and from the front right and front left.
POSES = {"front": Camera().pose, "right": look_at((0.25, -0.65, 0.6), (0.0, 0.0, 0.02)),
         "left": look_at((-0.2, -0.7, 0.65), (0.0, 0.0, 0.02))}
SEEDS = (None, *range(10))  # None: the noise-free render


def timing() -> None:
    """Print the best time of each stage on the 'apart' frame and on the grids, and the ratios to the target."""
    scene = known_scenes()["apart"]
    timed_frame(f"{scene.name}: table and {len(scene.shapes)} objects", render(scene.shapes, noise=0.002, seed=1))
    for count in GRIDS:
        timed_frame(f"a grid of {count} boxes", render(grid(count), noise=0.002, seed=1))


def grid(count: int) -> list[Box]:
    """``count`` boxes of 6 to 9 cm in rows of eight, 12 cm apart, on the table (world frame, metres)."""
    rng = np.random.default_rng(count)
    boxes = []
    for index in range(count):
        row, column = divmod(index, 8)
        size = rng.uniform(0.06, 0.09, 3)
        boxes.append(Box(f"box{index}", (-0.42 + 0.12 * column, -0.25 + 0.12 * row, size[2] / 2), tuple(size)))
    return boxes


def timed_frame(what: str, frame) -> None:
    """Perceive ``frame`` RUNS times; print each stage's best time, the total and its ratio to the target."""
    points = frame.points_camera()
    valid = int(np.isfinite(points).all(axis=1).sum())
    best: dict[str, float] = {}
    totals = []
    for _ in range(RUNS):
        start = time.perf_counter()
        result = perceive(points, camera_pose=frame.camera.pose)
        totals.append(time.perf_counter() - start)
        for stage, seconds in result.timings.items():
            best[stage] = min(best.get(stage, np.inf), seconds)
    print(f"frame {frame.camera.width} x {frame.camera.height} ({what}), {valid} valid points; found "
          f"{len(result.ids) - 1} objects and the table")
    print("  " + "  ".join(f"{stage} {seconds * 1000:.1f}" for stage, seconds in best.items()) + " (ms)")
    total = min(totals)
    print(f"  total {total * 1000:.1f} ms (best of {RUNS}; median {np.median(totals) * 1000:.1f} ms); ratio to the "
          f"{TARGET * 1000:.0f} ms target: {total / TARGET:.2f}")


def problems(scene, frame, result) -> list[str]:
    """What is wrong with ``result`` against the truth of ``scene`` and ``frame`` (empty: all right)."""
    found = []
    truth = frame.labels.reshape(-1)
    if sorted(result.ids) != sorted(frame.names):
        found.append(f"objects {sorted(result.ids)}")
    else:
        for index, name in enumerate(frame.names):
            mine, true = result.point_labels == result.ids.index(name), truth == index
            iou = (mine & true).sum() / (mine | true).sum()
            if iou < 0.9:
                found.append(f"{name} IoU {iou:.3f}")
    touching, support = scene_graph(result)
    if touching != set(scene.touching) or support != scene.support:
        found.append("graph")
    return found


def robustness() -> None:
    """Print, per pose and scene, how many frames come out right, and each frame that does not."""
    right = total = 0
    for pose_name, pose in POSES.items():
        for name, scene in known_scenes().items():
            good = 0
            for seed in SEEDS:
                camera = Camera(pose=pose)
                frame = render(scene.shapes, camera=camera) if seed is None else \
                    render(scene.shapes, camera=camera, noise=0.002, seed=seed)
                result = perceive(frame.points_camera(), camera_pose=pose, labels=frame.labels.reshape(-1),
                                  label_names=dict(enumerate(frame.names)))
                found = problems(scene, frame, result)
                good += not found
                if found:
                    print(f"    {pose_name} {name} {'clean' if seed is None else f'seed {seed}'}: {'; '.join(found)}")
            print(f"  {pose_name:6s} {name:8s} {good:2d} / {len(SEEDS)} frames right")
            right += good
            total += len(SEEDS)
    print(f"robustness: {right} / {total} frames right (clean and seeds 0-9, 2 mm noise); ratio to the baseline "
          f"(all): {right / total:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robustness", action="store_true", help="also run the sweep over poses and noise draws")
    args = parser.parse_args()
    timing()
    if args.robustness:
        robustness()


if __name__ == "__main__":
    main()
