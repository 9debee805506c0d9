"""Reading clouds (geometry/io/clouds.py): unreadable files, non-real coordinates, bad names and truncated PLY files are
one-line CloudErrors."""

import zipfile
from pathlib import Path

import numpy as np
import pytest

from geometry.arrays import check_points, finite_rows
from geometry.io.clouds import (load_npy, load_npz, read_labelled_cloud, read_object_cloud,
                             write_labelled_cloud)
from reasoner.errors import CloudError

POINTS = np.random.default_rng(0).uniform(-0.1, 0.1, (40, 3))
LABELS = np.repeat([0, 1], 20)


@pytest.fixture
def good(tmp_path):
    path = tmp_path / "good.npz"
    write_labelled_cloud(path, {"cup": POINTS[:20], "box": POINTS[20:]})
    return path


def _npz_with(tmp_path, **arrays):
    path = tmp_path / "cloud.npz"
    np.savez(path, **{"points": POINTS, "labels": LABELS, "names": np.array(["cup", "box"]), **arrays})
    return path


def _corrupt(path):
    """Flip the bytes in the middle of the first member's data, keeping the zip directory intact."""
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as archive:
        info = archive.infolist()[0]
    middle = info.header_offset + 30 + len(info.filename) + info.compress_size // 2
    data[middle:middle + 16] = bytes(255 - b for b in data[middle:middle + 16])
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("make, message", [
    (lambda path, good: path.write_bytes(b""), "not a zip archive"),
    (lambda path, good: path.write_bytes(good.read_bytes()[:200]), "not a zip archive"),
    (lambda path, good: path.write_bytes(b"hello"), "not a zip archive"),
    (lambda path, good: np.save(open(path, "wb"), POINTS), "not a zip archive"),
    (lambda path, good: (path.write_bytes(good.read_bytes()), _corrupt(path)), "array 'points'"),
    (lambda path, good: zipfile.ZipFile(path, "w").writestr("points.npy", "garbage"), "'points' is not a .npy array"),
])
def test_unreadable_npz_files_are_cloud_errors(tmp_path, good, make, message):
    path = tmp_path / "bad.npz"
    make(path, good)
    with pytest.raises(CloudError, match=f"^{path}: not a readable .npz file .*{message}"):
        load_npz(path, ("points",))


def test_an_object_array_is_named_in_the_error(tmp_path):
    path = _npz_with(tmp_path, names=np.array(["cup", None], dtype=object))
    with pytest.raises(CloudError, match="not a readable .npz file [(]array 'names': Object arrays cannot be loaded"):
        read_labelled_cloud(path)


def test_missing_npz_and_directories_say_so(tmp_path):
    with pytest.raises(CloudError, match="missing.npz: no such file$"):
        read_labelled_cloud(tmp_path / "missing.npz")
    (tmp_path / "dir.npz").mkdir()
    with pytest.raises(CloudError, match="dir.npz: is a directory"):
        read_labelled_cloud(tmp_path / "dir.npz")


@pytest.mark.parametrize("points", [POINTS.astype(str), POINTS > 0, POINTS + 1j,
                                    np.zeros(40, dtype=[("x", float), ("y", float), ("z", float)])],
                         ids=["strings", "bool", "complex", "structured"])
def test_points_of_a_non_real_type_are_refused(points):
    with pytest.raises(CloudError, match="^cloud: expected real numbers, got values of type"):
        check_points(points)


def test_integer_points_are_accepted_as_floats():
    assert check_points(np.array([[1, 2, 3]], dtype=np.uint16)).dtype == np.float64


@pytest.mark.parametrize("names, message", [
    (np.array("cup"), r"names must be a 1-D array of strings, got shape \(\)"),
    (np.array([["cup"], ["box"]]), r"names must be a 1-D array of strings, got shape \(2, 1\)"),
    (np.array([1, 2]), "names must be a 1-D array of strings"),
    (np.array(["cup", ""]), "name 1 is empty"),
])
def test_names_must_be_a_1d_array_of_non_empty_strings(tmp_path, names, message):
    with pytest.raises(CloudError, match=message):
        read_labelled_cloud(_npz_with(tmp_path, names=names))


def test_bytes_names_are_read_as_text(tmp_path):
    assert list(read_labelled_cloud(_npz_with(tmp_path, names=np.array([b"cup", b"box"])))) == ["cup", "box"]


def _ply(path, header_count, rows, properties="xyz", form="ascii"):
    header = [b"ply", f"format {form} 1.0".encode(), f"element vertex {header_count}".encode()]
    header += [f"property float {axis}".encode() for axis in properties] + [b"end_header"]
    if form == "ascii":
        data = b"".join(" ".join(map(str, row)).encode() + b"\n" for row in rows)
    else:
        data = np.asarray(rows, dtype="<f4").tobytes()
    path.write_bytes(b"\n".join(header) + b"\n" + data)
    return path


def test_a_complete_ply_is_read(tmp_path):
    for form in ("ascii", "binary_little_endian"):
        points = read_object_cloud(_ply(tmp_path / f"{form}.ply", 20, POINTS[:20], form=form))
        assert np.allclose(points, POINTS[:20], atol=1e-6)


@pytest.mark.parametrize("form", ["ascii", "binary_little_endian"])
def test_a_truncated_ply_is_refused(tmp_path, form):
    # open3d reads the 2990 missing vertices as (0, 0, 0) and says nothing that a caller can see.
    path = _ply(tmp_path / "cup.ply", 3000, POINTS[:10], form=form)
    with pytest.raises(CloudError, match="cup.ply: not a readable PLY file [(]truncated"):
        read_object_cloud(path)


def test_a_ply_without_z_is_refused(tmp_path):
    # open3d leaves z as whatever memory held (values like 4.6e-310).
    path = _ply(tmp_path / "flat.ply", 20, POINTS[:20, :2], properties="xy")
    with pytest.raises(CloudError, match="flat.ply: not a readable PLY file [(]its vertices have no z[)]"):
        read_object_cloud(path)


def test_a_file_that_is_no_ply_is_refused(tmp_path):
    (tmp_path / "text.ply").write_text("hello\n")
    with pytest.raises(CloudError, match="text.ply: not a readable PLY file [(]no PLY header[)]"):
        read_object_cloud(tmp_path / "text.ply")


@pytest.mark.parametrize("name, read", [("cloud.npy", load_npy), ("cloud.ply", read_object_cloud)])
def test_a_file_that_cannot_be_opened_is_a_cloud_error(tmp_path, monkeypatch, name, read):
    path = tmp_path / name
    path.write_bytes(b"ply\n")  # running as root, chmod would not stop the read: make opening fail instead

    opened = Path.open

    def refuse(self, *args, **kwargs):
        if self == path:
            raise PermissionError(13, "Permission denied", str(self))
        return opened(self, *args, **kwargs)

    monkeypatch.setattr(Path, "open", refuse)
    with pytest.raises(CloudError, match=f"{name}: cannot be read .Permission denied.$"):
        read(path)


def test_finite_rows_are_the_rows_with_three_finite_coordinates():
    points = np.array([[0.0, 1.0, 2.0], [np.nan, 0.0, 0.0], [0.0, np.inf, 0.0], [0.0, 0.0, -np.inf], [1e308, 1e308, 1]])
    assert finite_rows(points).tolist() == [True, False, False, False, True]
