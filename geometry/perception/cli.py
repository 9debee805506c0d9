"""``afford perceive``: segment a cloud or depth image; write the scene JSON, its clouds and a picture.

``afford perceive INPUT [--camera-pose POSE] [--labels LABELS [--label-names NAMES.json]] [--intrinsics K.json]
[--color RGB.png] [--depth-scale S] [--out SCENE.json] [--plot FILE.png] [--store DIR [--observed TIME]]`` writes
SCENE.json in the reasoner's format with ``clouds`` naming SCENE.npz beside it (labelled cloud: points in the output
frame, one name per object), and optionally a picture of the segments coloured, with the touching graph drawn over
them (lines; arrows for ``on``). ``--store`` adds the perceived frame with its affordances to a store of scenes
(reasoner.store, as ``afford store add`` does) as the named graph of its scene (the input's stem) observed at
``--observed`` (default now). Without ``--out`` or ``--store`` the scene JSON is printed. The output paths, the
store and the time are checked before any work: each path must be a file in an existing directory, and none may be
an input or another output.

Several INPUTs are several views of one table (``geometry.perception.fusion``), fused into one scene graph in the
world frame: each needs its ``--camera-pose``, given once per INPUT in the same order; ``--labels``,
``--label-names`` and ``--color`` are given for none of them or once per INPUT, ``--intrinsics`` once for all or
once per INPUT. The picture shows the fused objects as the first view sees them.

``afford perceive --watch DIR [--idle SECONDS] [--camera-pose POSE] [--intrinsics K.json] [--depth-scale S]`` reads
the depth images that are or appear in DIR, in name order, as a stream of one camera
(``geometry.perception.stream``): a frame whose depth did not change reuses the last segmentation, and the scene
graph is printed, one JSON line ``{"frame": FILE, ...the scene...}``, for the first frame and whenever it changes;
``--idle`` stops after that many seconds without a new frame (otherwise Ctrl-C stops)."""

from __future__ import annotations

import argparse
import json
from contextlib import contextmanager
from pathlib import Path

from geometry.io.frames import read_pose
from reasoner.errors import CloudError, OutputError
from reasoner.scene import scene_to_dict


def register(subparsers) -> None:
    """Add the ``perceive`` subparser to ``subparsers`` (argparse's, from ``add_subparsers()``)."""
    parser = subparsers.add_parser(
        "perceive", help="segment a point cloud or depth image into a scene (LCCP, touching and support)",
        description="Segment a PLY/PCD cloud, a labelled .npz or a depth image with LCCP and write the scene graph.")
    parser.add_argument("input", nargs="*", help="a .ply or .pcd cloud, a labelled .npz, or a depth image (.png, 16 "
                                                 "bit); several: views of one table, fused into one scene graph")
    parser.add_argument("--camera-pose", action="append", help="camera-to-world 4 x 4 matrix, row-major: 16 numbers, "
                        "or a .npy/.txt file of 16 numbers in any shape (4 x 4, 1 x 16 ...); cloud files are then in "
                        "the world frame, and so is the output; once per INPUT when there are several")
    parser.add_argument("--labels", action="append", help="label source: a labelled .npz, an .npy or a label image "
                                                          "(one integer per point or pixel, negative for unknown)")
    parser.add_argument("--label-names", action="append", help="JSON mapping from label to name, e.g. "
                                                               "{\"3\": \"cup\"}")
    parser.add_argument("--intrinsics", action="append", help="open3d's pinhole intrinsic JSON for a depth image "
                                                              "(default: PrimeSense 640 x 480)")
    parser.add_argument("--color", action="append", help="colour image matching the depth image")
    parser.add_argument("--depth-scale", type=float, default=1000.0, help="depth units per metre (default 1000)")
    parser.add_argument("--sanity", choices=("on", "off"), default="on",
                        help="LCCP's sanity criterion (default on; PCL's class default is off)")
    parser.add_argument("--colour-split", choices=("on", "off"), default="on",
                        help="tell touching objects apart by their colours after the geometry, when the frame has "
                             "colours (default on; off for objects of several colours)")
    parser.add_argument("--min-segment-size", type=int, default=2,
                        help="merge segments of at most this many supervoxels into a neighbour, in LCCP and "
                             "again after the table split (default 2)")
    parser.add_argument("--out", help="scene JSON to write (not .npz: its clouds go to the .npz of the same stem)")
    parser.add_argument("--plot", help="picture of the segments and the touching graph (PNG, or the format the "
                                       "suffix names: .pdf, .svg, ...)")
    parser.add_argument("--store", metavar="DIR", help="add the frame and its affordances to this store of scenes "
                                                       "(afford store) as one named graph")
    parser.add_argument("--observed", metavar="TIME", help="with --store: when the frame was observed, ISO 8601 "
                                                           "(default: now; UTC if no zone)")
    parser.add_argument("--ontology", help="with --store: the ontology whose affordances are recorded (default: the "
                                           "shipped one)")
    parser.add_argument("--watch", metavar="DIR", help="read the depth images that are or appear in DIR as a stream "
                        "of one camera and print the scene graph (a JSON line) whenever it changes, instead of INPUT")
    parser.add_argument("--idle", type=float, metavar="SECONDS",
                        help="with --watch: stop after this many seconds without a new frame (default: never)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the perception pipeline on ``args.input`` and write or print the scene; return the exit code."""
    from geometry.perception.colours import ColourParams
    from geometry.perception.lccp import LCCPParams
    from geometry.perception.pipeline import PerceptionParams, perceive_file
    from geometry.perception.plot import plot_scene
    from geometry.perception.tabletop import TabletopParams

    params = PerceptionParams(lccp=LCCPParams(use_sanity_criterion=args.sanity == "on",
                                              min_segment_size=args.min_segment_size),
                              table=TabletopParams(min_segment_size=args.min_segment_size),
                              colour=ColourParams() if args.colour_split == "on" else None)
    if args.watch is not None or args.idle is not None:
        return watch(args, params)
    if not args.input:
        raise CloudError("perceive: give an INPUT (a cloud, a depth image, or several views of one table) or "
                         "--watch DIR")
    per_frame = per_frame_options(args)
    out, plot = check_outputs(args)
    poses = [read_pose(text) for text in per_frame["camera_pose"]]
    with _store(args) as (store, kb, observed):
        if len(args.input) == 1:
            result, observation = perceive_file(args.input[0], poses[0], *(per_frame[option][0] for option in (
                "labels", "label_names", "intrinsics", "color")), args.depth_scale, params)
        else:
            from geometry.io.frames import read_observation
            from geometry.perception.fusion import perceive_files

            fusion = perceive_files(args.input, poses, per_frame["labels"], per_frame["label_names"],
                                    per_frame["intrinsics"], per_frame["color"], args.depth_scale, params,
                                    name=Path(args.input[0]).stem)
            result = fusion.in_view(0)  # the fused scene, and the first frame's points labelled for the picture
            observation = None if plot is None else read_observation(args.input[0], poses[0],
                                                                     per_frame["intrinsics"][0],
                                                                     depth_scale=args.depth_scale)
        if out is not None:
            write_scene(out, result)
            print(f"wrote {out} and {out.with_suffix('.npz')} ({len(result.ids)} objects)")
        elif store is None:
            print(json.dumps(scene_to_dict(result.scene), indent=2))
        if store is not None:
            seen = store.add(kb, result.scene, observed)
            print(f"added scene {seen.scene!r} observed at {seen.observed} as <{seen.graph}> ({seen.triples:,} "
                  "triples)")
    if plot is not None:
        plot_scene(result, observation, plot)
        print(f"wrote {plot}")
    return 0


@contextmanager
def _store(args: argparse.Namespace):
    """With --store: the store opened, the knowledge base read and the --observed time (None: now), before any
    perception (a folder that is no store, a store another process holds, a bad time fail at once); else Nones.
    StoreError for --observed or --ontology without --store."""
    from reasoner.errors import StoreError

    if args.store is None:
        for option, value in (("--observed", args.observed), ("--ontology", args.ontology)):
            if value is not None:
                raise StoreError(f"{option} is for --store: give the store to add the frame to")
        yield None, None, None
        return
    from reasoner.knowledge import load_knowledge_base
    from reasoner.store import observed_time, open_store

    observed = observed_time(args.observed)
    kb = load_knowledge_base(args.ontology)
    with open_store(args.store) as store:
        yield store, kb, observed


def watch(args: argparse.Namespace, params) -> int:
    """``afford perceive --watch DIR``: print the scene graph of the stream of depth images in DIR whenever it
    changes (module docstring); CloudError for options that are not for a stream."""
    from geometry.perception.stream import perceive_stream, watched_frames

    if args.watch is None:
        raise CloudError("--idle: only with --watch DIR")
    given = [flag for flag, value in (("INPUT", args.input), ("--out", args.out), ("--plot", args.plot),
                                      ("--labels", args.labels), ("--label-names", args.label_names),
                                      ("--color", args.color), ("--store", args.store),
                                      ("--observed", args.observed), ("--ontology", args.ontology)) if value]
    given += [flag for flag, value in (("--camera-pose", args.camera_pose), ("--intrinsics", args.intrinsics))
              if value and len(value) > 1]
    if given:
        raise CloudError(f"--watch: not with {', '.join(given)} (--watch prints each scene graph that changes, "
                         "of one camera: at most one --camera-pose and one --intrinsics)")
    if args.idle is not None and not args.idle >= 0:
        raise CloudError(f"--idle: expected a number of seconds, at least 0, got {args.idle}")
    frames = watched_frames(args.watch, read_pose((args.camera_pose or [None])[0]), (args.intrinsics or [None])[0],
                            args.depth_scale, args.idle)
    for update in perceive_stream(frames, params):
        print(json.dumps({"frame": update.name, **scene_to_dict(update.perception.scene)}), flush=True)
    return 0


def per_frame_options(args: argparse.Namespace) -> dict[str, list]:
    """The options given per INPUT (``camera_pose``, ``labels``, ``label_names``, ``intrinsics``, ``color``), each a
    list with one entry (None: not given) per INPUT; CloudError unless each is given as often as the usage says
    (module docstring)."""
    count = len(args.input)
    lists = {}
    for option in ("camera_pose", "labels", "label_names", "intrinsics", "color"):
        given = getattr(args, option) or []
        flag = "--" + option.replace("_", "-")
        if count > 1 and option == "camera_pose" and len(given) != count:
            raise CloudError(f"{flag}: several frames need one camera pose each, in their order ({count} frames, "
                             f"{len(given)} poses)")
        if option == "intrinsics" and len(given) == 1:
            given = given * count
        if len(given) not in (0, count):
            times = "once" if count == 1 else f"once per INPUT ({count} times) or not at all"
            raise CloudError(f"{flag}: given {len(given)} times; give it {times}")
        lists[option] = given or [None] * count
    return lists


def check_outputs(args: argparse.Namespace) -> tuple[Path | None, Path | None]:
    """The scene JSON (``--out``; None: print the scene) and the picture (``--plot``) to write, or OutputError if
    one cannot be written or would overwrite an input file or another output (the JSON's .npz included)."""
    from geometry.io.pictures import check_plot_path
    from reasoner.inputs import output_file

    outputs: list[tuple[str, Path]] = []
    if args.out is not None:
        out = output_file(args.out, "--out")
        if out.suffix.lower() == ".npz":
            raise OutputError(f"{out}: --out names the scene JSON, whose clouds go to the .npz of the same stem; "
                              "give it another suffix (.json)")
        outputs += [("--out", out), ("the clouds of --out", output_file(out.with_suffix(".npz"), "--out"))]
    if args.plot is not None:
        outputs.append(("--plot", check_plot_path(args.plot)))
    given = [*args.input] + [name for option in ("camera_pose", "labels", "label_names", "intrinsics", "color")
                             for name in getattr(args, option) or []]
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
    from geometry.io.clouds import write_labelled_cloud

    clouds = out.with_suffix(".npz")
    try:
        write_labelled_cloud(clouds, result.clouds)
        out.write_text(json.dumps({**scene_to_dict(result.scene), "clouds": clouds.name}, indent=2) + "\n")
    except OSError as error:
        raise OutputError(f"{error.filename or out}: cannot be written ({error.strerror or error})") from None
