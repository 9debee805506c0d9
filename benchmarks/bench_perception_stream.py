"""A stream of one camera (geometry.perception.stream): one second at 30 Hz of a synthetic 640 x 480 scene, fresh 2 mm
depth noise in every frame, the ball put on the box at frame 15.

Prints the time per frame of the stream (reusing the last segmentation while the depth does not change) against the
baseline, perceiving every frame, their ratio, the time a reused frame takes (the 30 Hz budget is 33 ms), how many
frames were segmented and the frames reported. Run: .venv/bin/python benchmarks/bench_perception_stream.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from geometry.perception.fusion import View  # noqa: E402
from geometry.perception.pipeline import perceive  # noqa: E402
from geometry.perception.stream import perceive_stream  # noqa: E402
from geometry.synthetic.raycast import Box, Camera, Sphere, look_at, render  # noqa: E402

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


if __name__ == "__main__":
    main()
