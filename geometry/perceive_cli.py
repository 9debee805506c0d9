"""``afford perceive``: segment a cloud or depth image; write the scene JSON, its clouds and a picture.

``afford perceive INPUT [--camera-pose POSE] [--labels LABELS [--label-names NAMES.json]] [--intrinsics K.json]
[--color RGB.png] [--depth-scale S] [--out SCENE.json] [--plot FILE.png]`` writes SCENE.json in the reasoner's format
with ``clouds`` naming SCENE.npz beside it (labelled cloud: points in the output frame, one name per object), and
optionally a picture of the segments coloured, with the touching graph drawn over them (lines; arrows for ``on``).
Without ``--out`` the scene JSON is printed. The output paths are checked before any work: each must be a file in an
existing directory, and none may be an input or another output.
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import numpy as np

from reasoner.errors import CloudError, OutputError


def register(subparsers) -> None:
    """Add the ``perceive`` subparser to ``subparsers`` (argparse's, from ``add_subparsers()``)."""
    parser = subparsers.add_parser(
        "perceive", help="segment a point cloud or depth image into a scene (LCCP, touching and support)",
        description="Segment a PLY/PCD cloud, a labelled .npz or a depth image with LCCP and write the scene graph.")
    parser.add_argument("input", help="a .ply or .pcd cloud, a labelled .npz, or a depth image (.png, 16 bit)")
    parser.add_argument("--camera-pose", help="camera-to-world 4 x 4 matrix, row-major: 16 numbers, or a .npy/.txt "
                                              "file of 16 numbers in any shape (4 x 4, 1 x 16 ...); cloud files are "
                                              "then in the world frame, and so is the output")
    parser.add_argument("--labels", help="label source: a labelled .npz, an .npy or a label image (one integer "
                                         "per point or pixel, negative for unknown)")
    parser.add_argument("--label-names", help="JSON mapping from label to name, e.g. {\"3\": \"cup\"}")
    parser.add_argument("--intrinsics", help="open3d's pinhole intrinsic JSON for a depth image "
                                             "(default: PrimeSense 640 x 480)")
    parser.add_argument("--color", help="colour image matching the depth image")
    parser.add_argument("--depth-scale", type=float, default=1000.0, help="depth units per metre (default 1000)")
    parser.add_argument("--sanity", choices=("on", "off"), default="on",
                        help="LCCP's sanity criterion (default on; PCL's class default is off)")
    parser.add_argument("--min-segment-size", type=int, default=2,
                        help="merge segments of at most this many supervoxels into a neighbour, in LCCP and "
                             "again after the table split (default 2)")
    parser.add_argument("--out", help="scene JSON to write (not .npz: its clouds go to the .npz of the same stem)")
    parser.add_argument("--plot", help="picture of the segments and the touching graph (PNG, or the format the "
                                       "suffix names: .pdf, .svg, ...)")
    parser.set_defaults(run=run)


def read_pose(text: str | None) -> np.ndarray | None:
    """A camera pose: 16 numbers separated by spaces or commas, or in a .npy or text file in any shape (4 x 4,
    1 x 16 ...), read row-major as a 4 x 4 matrix. A single word is a file name."""
    if text is None:
        return None
    words = text.replace(",", " ").split()
    if Path(text).exists() or len(words) == 1:
        return _read_pose_file(Path(text))
    try:
        numbers = [float(word) for word in words]
    except ValueError as error:
        raise CloudError(f"--camera-pose: neither a file nor 16 numbers ({error})") from None
    if len(numbers) != 16:
        raise CloudError(f"--camera-pose: expected 16 numbers, got {len(numbers)}")
    return np.array(numbers).reshape(4, 4)


def _read_pose_file(path: Path) -> np.ndarray:
    """The 16 numbers of the .npy or text file at ``path`` as a 4 x 4 matrix (row-major), or raise CloudError saying
    why there is none."""
    from geometry.clouds import check_file, load_npy

    if check_file(path).suffix.lower() == ".npy":
        pose = load_npy(path)
    else:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # numpy's warning of an empty file: the shape below says it
                pose = np.loadtxt(path, ndmin=2)
        except (OSError, ValueError) as error:
            raise CloudError(f"{path}: not a text file of numbers ({error})") from None
    if pose.size != 16:
        raise CloudError(f"{path}: expected 16 numbers (a 4 x 4 matrix), got shape {pose.shape}")
    return pose.reshape(4, 4)


def run(args: argparse.Namespace) -> int:
    """Run the perception pipeline on ``args.input`` and write or print the scene; return the exit code."""
    from geometry.lccp import LCCPParams
    from geometry.perception import PerceptionParams, perceive_file
    from geometry.tabletop import TabletopParams

    out, plot = check_outputs(args)
    params = PerceptionParams(lccp=LCCPParams(use_sanity_criterion=args.sanity == "on",
                                              min_segment_size=args.min_segment_size),
                              table=TabletopParams(min_segment_size=args.min_segment_size))
    result, observation = perceive_file(args.input, read_pose(args.camera_pose), args.labels, args.label_names,
                                        args.intrinsics, args.color, args.depth_scale, params)
    if out is not None:
        write_scene(out, result)
        print(f"wrote {out} and {out.with_suffix('.npz')} ({len(result.ids)} objects)")
    else:
        print(json.dumps(result.scene, indent=2))
    if plot is not None:
        plot_scene(result, observation, plot)
        print(f"wrote {plot}")
    return 0


def check_outputs(args: argparse.Namespace) -> tuple[Path | None, Path | None]:
    """The scene JSON (``--out``; None: print the scene) and the picture (``--plot``) to write, or OutputError if
    one cannot be written or would overwrite an input file or another output (the JSON's .npz included)."""
    from reasoner.inputs import output_file
    from geometry.plot import check_plot_path

    outputs: list[tuple[str, Path]] = []
    if args.out is not None:
        out = output_file(args.out, "--out")
        if out.suffix.lower() == ".npz":
            raise OutputError(f"{out}: --out names the scene JSON, whose clouds go to the .npz of the same stem; "
                              "give it another suffix (.json)")
        outputs += [("--out", out), ("the clouds of --out", output_file(out.with_suffix(".npz"), "--out"))]
    if args.plot is not None:
        outputs.append(("--plot", check_plot_path(args.plot)))
    given = (args.input, args.camera_pose, args.labels, args.label_names, args.intrinsics, args.color)
    taken = {Path(name).resolve(): f"the input {name}" for name in given if name}
    for option, path in outputs:
        if path.resolve() in taken:
            raise OutputError(f"{path}: {option} would overwrite {taken[path.resolve()]}")
        taken[path.resolve()] = option
    paths = dict(outputs)
    return paths.get("--out"), paths.get("--plot")


def write_scene(out: Path, result) -> None:
    """Write the scene of ``result`` (a Perception) to ``out`` with ``clouds`` naming the .npz of the same stem,
    written beside it; OutputError if a file cannot be written."""
    from geometry.clouds import write_labelled_cloud

    clouds = out.with_suffix(".npz")
    try:
        write_labelled_cloud(clouds, result.clouds)
        out.write_text(json.dumps({**result.scene, "clouds": clouds.name}, indent=2) + "\n")
    except OSError as error:
        raise OutputError(f"{error.filename or out}: cannot be written ({error.strerror or error})") from None


def plot_scene(result, observation, path: str | Path) -> None:
    """Draw the segments (one colour each; image layout for a depth image, else the camera's projection) with the
    touching graph over them: a line per touching pair, an arrow from each object to its support; write it to
    ``path``."""
    from geometry.plot import _pyplot, _save

    plt = _pyplot()
    points = observation.points
    labels = result.point_labels
    colours = plt.get_cmap("tab20")(np.arange(len(result.ids)) % 20)
    figure, axes = plt.subplots(figsize=(8, 6))
    if observation.shape is not None:
        height, width = observation.shape
        image = np.ones((height * width, 3))
        known = labels >= 0
        image[known] = colours[labels[known], :3]
        axes.imshow(image.reshape(height, width, 3))
        v, u = np.divmod(np.arange(height * width), width)
        pixels = np.column_stack([u, v]).astype(float)
    else:
        finite = np.isfinite(points).all(axis=1) & (points[:, 2] > 0)
        pixels = np.full((len(points), 2), np.nan)
        pixels[finite] = points[finite, :2] / points[finite, 2:3]  # a unit-focal pinhole projection
        known = (labels >= 0) & finite
        axes.scatter(pixels[known, 0], pixels[known, 1], c=colours[labels[known]], s=1, linewidths=0)
        axes.invert_yaxis()
        axes.set_aspect("equal")
    centres = {}
    for index, identifier in enumerate(result.ids):
        mine = (labels == index) & np.isfinite(pixels).all(axis=1)
        if mine.any():
            centres[identifier] = np.median(pixels[mine], axis=0)
    for a, b in result.scene["touching"]:
        if a in centres and b in centres:
            axes.plot(*zip(centres[a], centres[b]), color="black", linewidth=2)
    for entry in result.scene["objects"]:
        if "on" in entry and entry["id"] in centres and entry["on"] in centres:
            start, end = centres[entry["id"]], centres[entry["on"]]
            axes.annotate("", xy=end, xytext=start, arrowprops=dict(arrowstyle="-|>", color="black", linewidth=2,
                                                                     shrinkA=12, shrinkB=12, mutation_scale=18))
    for identifier, centre in centres.items():
        axes.text(*centre, identifier, ha="center", va="center", fontsize=8,
                  bbox=dict(boxstyle="round", facecolor="white", alpha=0.8))
    axes.set_title(f"{result.scene['name']}: segments, touching (lines) and support (arrows)")
    axes.set_xticks([])
    axes.set_yticks([])
    _save(figure, path)
