"""Our supervoxels + LCCP against PCL's own (benchmarks/pcl_lccp, built here in /tmp) on the same PCD clouds.

Needs Debian's libpcl-dev, cmake and a C++ compiler. For each synthetic frame (the known scenes: the noise-free
render and two noise draws each) and each of PCL's LCCP switch settings, prints the adjusted Rand index of our
point labels against PCL's, and the time ratio (ours / PCL, best of a few runs each, segmentation only: supervoxels + LCCP).
Targets: ARI >= 0.95 (issue 4), and faster than PCL (issue 12: a time ratio below 1; issue 4 allowed 3).
Run: .venv/bin/python benchmarks/compare_pcl.py
"""

from __future__ import annotations

import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from sklearn.metrics import adjusted_rand_score

from geometry.perception.lccp import LCCPParams, lccp
from geometry.perception.supervoxels import SupervoxelParams, supervoxels
from geometry.synthetic.raycast import known_scenes, render, write_cloud

SOURCE = Path(__file__).resolve().parent / "pcl_lccp"
BUILD = Path(tempfile.gettempdir()) / "affordances_pcl_lccp_build"
RUNS = 3
SETTINGS = {"PCL example defaults": (False, False), "sanity criterion": (False, True),
            "extended convexity": (True, False)}


def build() -> Path:
    """Configure and build the C++ program in /tmp; return the executable."""
    BUILD.mkdir(parents=True, exist_ok=True)
    # Debian's VTK config may report an error about MPI targets that PCL's segmentation does not use; the
    # Makefile is still generated, so the build step decides.
    subprocess.run(["cmake", str(SOURCE), "-DCMAKE_BUILD_TYPE=Release"], cwd=BUILD, capture_output=True)
    subprocess.run(["make"], cwd=BUILD, check=True, capture_output=True)
    return BUILD / "lccp_labels"


def run_pcl(program: Path, cloud: Path, extended: bool, sanity: bool) -> tuple[np.ndarray, float]:
    """PCL's LCCP labels (one per point, 0 unlabelled) and its best time in seconds."""
    params = SupervoxelParams()
    best = np.inf
    for _ in range(RUNS):
        out = cloud.with_suffix(".labels.txt")
        printed = subprocess.run(
            [str(program), str(cloud), str(out), str(params.voxel_resolution), str(params.seed_resolution),
             str(params.color_importance), str(params.spatial_importance), str(params.normal_importance),
             "10", "0.1", "0", str(int(extended)), str(int(sanity))],
            check=True, capture_output=True, text=True).stdout
        times = dict(line.split() for line in printed.splitlines())
        best = min(best, float(times["total_ms"]) / 1000)
    return np.loadtxt(out, dtype=np.int64)[:, 0], best


def run_ours(points: np.ndarray, extended: bool, sanity: bool) -> tuple[np.ndarray, float]:
    """Our LCCP labels (-1 unlabelled) and our best time in seconds."""
    params = LCCPParams(use_extended_convexity=extended, use_sanity_criterion=sanity)
    best = np.inf
    for _ in range(RUNS):
        start = time.perf_counter()
        sv = supervoxels(points)
        segments = lccp(sv, params=params)
        best = min(best, time.perf_counter() - start)
    labels = sv.point_labels
    return np.where(labels >= 0, segments[np.maximum(labels, 0)], -1), best


def main() -> None:
    import open3d as o3d

    program = build()
    print(f"{'cloud':18s} {'setting':22s} {'points':>7s} {'ARI':>7s} {'PCL ms':>7s} {'ours ms':>8s} {'ratio':>6s}")
    aris, ratios = [], []
    with tempfile.TemporaryDirectory() as folder:
        for name, scene in known_scenes().items():
            for seed in (None, 0, 1):  # None: the noise-free render
                cloud = Path(folder) / f"{name}_{'clean' if seed is None else seed}.pcd"
                frame = render(scene.shapes) if seed is None else render(scene.shapes, noise=0.002, seed=seed)
                write_cloud(frame, cloud)
                points = np.asarray(o3d.io.read_point_cloud(str(cloud)).points)  # exactly what PCL reads
                for setting, (extended, sanity) in SETTINGS.items():
                    theirs, pcl_time = run_pcl(program, cloud, extended, sanity)
                    ours, our_time = run_ours(points, extended, sanity)
                    ari = adjusted_rand_score(theirs, ours)
                    aris.append(ari)
                    ratios.append(our_time / pcl_time)
                    print(f"{cloud.stem:18s} {setting:22s} {len(points):7d} {ari:7.4f} {pcl_time * 1000:7.1f} "
                          f"{our_time * 1000:8.1f} {our_time / pcl_time:6.2f}")
    print(f"ARI: min {min(aris):.4f}, median {np.median(aris):.4f} (target >= 0.95)")
    print(f"time ratio ours / PCL: median {np.median(ratios):.2f}, max {max(ratios):.2f} (target < 1: faster than PCL)")


if __name__ == "__main__":
    main()
