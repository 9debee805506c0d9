"""Reading and checking point clouds: a labelled scene cloud (.npz) or one object's cloud (PLY, PCD).

All coordinates are in metres, in the frame the file was written in (for a camera: the camera frame).
A labelled scene cloud is an ``.npz`` with ``points`` (N x 3 float), ``labels`` (N ints) and ``names``
(one string per label value: label ``i`` is the object ``names[i]``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from reasoner.errors import CloudError


def check_points(points: np.ndarray, what: str = "cloud") -> np.ndarray:
    """Return ``points`` as a float64 (N, 3) array, or raise CloudError naming what is wrong."""
    array = np.asarray(points, dtype=float)
    if array.ndim != 2 or array.shape[1] != 3:
        raise CloudError(f"{what}: expected an N x 3 array of points, got shape {array.shape}")
    if len(array) == 0:
        raise CloudError(f"{what}: the cloud is empty")
    if not np.isfinite(array).all():
        raise CloudError(f"{what}: the cloud has NaN or infinite coordinates")
    return array


def load_npz(path: Path) -> np.lib.npyio.NpzFile:
    """Open the .npz file at ``path`` (no pickles), or raise CloudError saying it is not readable."""
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError) as error:
        raise CloudError(f"{path}: not a readable .npz file ({error})") from None


def read_labelled_cloud(path: str | Path) -> dict[str, np.ndarray]:
    """Read a labelled scene cloud (.npz with points, labels, names) into {object name: (N, 3) points}."""
    path = Path(path)
    data = load_npz(path)
    missing = {"points", "labels", "names"} - set(data.files)
    if missing:
        raise CloudError(f"{path}: the .npz lacks {', '.join(sorted(missing))}")
    points = check_points(data["points"], str(path))
    labels = np.asarray(data["labels"])
    names = [str(name) for name in data["names"]]
    if labels.shape != (len(points),) or not np.issubdtype(labels.dtype, np.integer):
        raise CloudError(f"{path}: labels must be one integer per point")
    if labels.min() < 0 or labels.max() >= len(names):
        raise CloudError(f"{path}: a label has no entry in names (labels 0..{len(names) - 1})")
    if len(set(names)) != len(names):
        raise CloudError(f"{path}: names are not unique")
    return {name: points[labels == index] for index, name in enumerate(names) if (labels == index).any()}


def stack_clouds(clouds: Mapping[str, np.ndarray]) -> tuple[list[str], np.ndarray, np.ndarray]:
    """The names of ``clouds``, their points checked and concatenated, and each point's index into the names."""
    names = list(clouds)
    points = np.concatenate([check_points(clouds[name], name) for name in names])
    labels = np.concatenate([np.full(len(clouds[name]), index) for index, name in enumerate(names)])
    return names, points, labels


def write_labelled_cloud(path: str | Path, clouds: Mapping[str, np.ndarray]) -> None:
    """Write {object name: (N, 3) points} as a labelled scene cloud (.npz)."""
    names, points, labels = stack_clouds(clouds)
    np.savez_compressed(path, points=points, labels=labels, names=np.array(names))


def read_object_cloud(path: str | Path) -> np.ndarray:
    """Read one object's cloud from a PLY or PCD file (open3d's readers) as an (N, 3) array."""
    import open3d as o3d  # imported here: reading a .npz must not need open3d

    path = Path(path)
    if path.suffix.lower() not in CLOUD_SUFFIXES:
        raise CloudError(f"{path}: not a PLY or PCD file")
    if not path.is_file():
        raise CloudError(f"{path}: no such file")
    cloud = o3d.io.read_point_cloud(str(path))
    return check_points(np.asarray(cloud.points), str(path))


#: Suffixes of the point-cloud files open3d reads here (PLY, PCD): one object's cloud, or a whole frame.
CLOUD_SUFFIXES = (".ply", ".pcd")


def read_clouds(paths: Sequence[str | Path]) -> dict[str, np.ndarray]:
    """{object name: (N, 3) points} from one labelled scene cloud (.npz) or from one PLY or PCD file per object,
    named by the file's stem (``cup.ply`` is the object ``cup``)."""
    paths = [Path(path) for path in paths]
    if len(paths) == 1 and paths[0].suffix.lower() == ".npz":
        return read_labelled_cloud(paths[0])
    if any(path.suffix.lower() == ".npz" for path in paths):
        raise CloudError("give either one labelled .npz or PLY/PCD files, one per object, not both")
    names = [path.stem for path in paths]
    for index, path in enumerate(paths):
        if path.stem in names[:index]:
            raise CloudError(f"{path}: a second cloud named {path.stem!r} (objects are named by the file's stem)")
    return {path.stem: read_object_cloud(path) for path in paths}
