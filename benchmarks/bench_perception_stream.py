"""A stream of one camera (geometry.perception.stream): one second at 30 Hz of a synthetic 640 x 480 scene, fresh 2 mm
depth noise in every frame, the ball put on the box at frame 15; and a grid of 24 boxes, one of which moves 2 cm.

Prints the time per frame of the stream (reusing the last segmentation while the depth does not change) against the
baseline, perceiving every frame, their ratio, the time a reused frame takes (the 30 Hz budget is 33 ms), how many
frames were segmented and the frames reported; then, for the grid, the changed frame segmented in part (the moved
box, its neighbours and the table around them) against the same frame segmented whole (best of 3 each), their
ratio, the share of the frame segmented, and the contacts on which the two differ.
Run: .venv/bin/python benchmarks/bench_perception_stream.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from geometry.perception.fusion import View  # noqa: E402
from geometry.perception.pipeline import perceive  # noqa: E402
from geometry.perception.pipeline import scene_graph  # noqa: E402
from geometry.perception.stream import StreamParams, perceive_stream  # noqa: E402
from geometry.synthetic.raycast import Box, Camera, Sphere, look_at, render  # noqa: E402
from bench_perception import grid  # noqa: E402

FRAMES, CHANGE, RATE = 30, 15, 30.0
CAMERA = Camera(pose=look_at((0.0, -0.8, 0.6), (0.05, 0.0, 0.05)))
BOX = Box("box", (0.0, 0.0, 0.075), (0.14, 0.14, 0.15))
SCENES = ((BOX, Sphere("ball", (0.25, 0.0, 0.05), 0.05)), (BOX, Sphere("ball", (0.0, 0.0, 0.2), 0.05)))


def views() -> list[View]:
    """The stream's frames, seeded: the ball beside the box, then on it from frame ``CHANGE``."""
    shots = [render(SCENES[int(index >= CHANGE)], CAMERA, noise=0.002, seed=index) for index in range(FRAMES)]
    return [View(shot.points_camera(), shot.camera.pose, name=f"frame {index}") for index, shot in enumerate(shots)]


def timed(frames: list[View], stamps: list[float]):
    """``frames``, noting the time each is asked for (and the end) in ``stamps``: the gaps are the stream's work on
    each frame."""
    for frame in frames:
        stamps.append(time.perf_counter())
        yield frame
    stamps.append(time.perf_counter())


def main() -> None:
    frames = views()
    start = time.perf_counter()
    for frame in frames:
        perceive(frame.points, camera_pose=frame.pose)
    every = (time.perf_counter() - start) / FRAMES
    stamps: list[float] = []
    updates = list(perceive_stream(timed(frames, stamps)))
    work = np.diff(stamps)
    segmented = updates[-1].segmented
    reused = np.sort(work)[:FRAMES - segmented]  # the segmented frames are the slowest by far
    print(f"{FRAMES} frames of 640 x 480 at {RATE:g} Hz, the scene changing at frame {CHANGE}")
    print(f"perceiving every frame (baseline): {every * 1000:7.1f} ms per frame")
    print(f"the stream:                        {work.mean() * 1000:7.1f} ms per frame; ratio baseline/stream "
          f"{every / work.mean():.1f}")
    print(f"a reused frame: {np.median(reused) * 1000:.1f} ms median, {reused.max() * 1000:.1f} ms at most (the "
          f"{RATE:g} Hz budget: {1000 / RATE:.0f} ms)")
    print(f"segmented {segmented} of {FRAMES} frames; reported: {', '.join(update.name for update in updates)}")
    in_part()


def in_part(count: int = 24, moved_box: int = 5) -> None:
    """The grid of ``count`` boxes, then the same with one box moved 2 cm (fresh noise), streamed with the change
    segmented in part and, as the baseline, whole."""
    boxes = grid(count)
    box = boxes[moved_box]
    moved = [*boxes[:moved_box], Box(box.name, (box.center[0] + 0.02, *box.center[1:]), box.size),
             *boxes[moved_box + 1:]]
    shots = [render(boxes, noise=0.002, seed=1), render(moved, noise=0.002, seed=2)]
    views = [View(shot.points_camera(), shot.camera.pose, shape=shot.depth.shape, name=f"frame {index}")
             for index, shot in enumerate(shots)]
    best, last = {}, {}
    for name, params in (("in part", StreamParams()), ("whole", StreamParams(part_share=0.0))):
        for _ in range(3):
            stamps: list[float] = []
            updates = list(perceive_stream(timed(views, stamps), stream=params))
            best[name] = min(best.get(name, float("inf")), stamps[2] - stamps[1])
        last[name] = updates[-1]
    assert last["in part"].in_part == 1 and last["whole"].in_part == 0
    part, whole = (scene_graph(last[name].perception)[0] for name in ("in part", "whole"))
    before = scene_graph(perceive(views[0].points, camera_pose=views[0].pose))[0]
    print(f"a grid of {count} boxes, one moved 2 cm: the changed frame segmented in part {best['in part'] * 1000:.1f} "
          f"ms, whole (baseline) {best['whole'] * 1000:.1f} ms; ratio whole/part {best['whole'] / best['in part']:.1f}; "
          f"{last['in part'].perception.segmented_share:.0%} of the frame segmented; {len(part ^ whole)} of "
          f"{len(part | whole)} touching pairs differ (the two frames segmented whole differ on {len(before ^ whole)}: "
          "the move and the noise)")


if __name__ == "__main__":
    main()
