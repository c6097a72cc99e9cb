"""Visual mesh files of catalog parts: reading STL (binary or ASCII) and OBJ into triangles.

A catalog part may name a mesh for its visual (``catalogs/README.md``); its collision geometry
stays the boxes. The reader is small and strict on purpose: a file that does not parse as a
whole is refused with the reason (a lenient loader returns an empty scene for a corrupt file,
which would only show up as a missing part in the viewer). Units are the file's own: the part's
``scale`` turns them into metres.
"""

from __future__ import annotations

import functools
import os
import struct
from pathlib import Path

import numpy as np

from ._limits import MAX_MESH_BYTES

#: The mesh file types a catalog may name, by suffix (lower case).
MESH_SUFFIXES = (".stl", ".obj")


class MeshFileError(ValueError):
    """A mesh file that cannot be used; the message says why (without the file's name)."""


def read_mesh(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3) float64 in the file's units, triangles (m, 3) int64) of an STL or OBJ file.

    Raises :class:`MeshFileError` for a missing, unreadable, oversized, empty or malformed file.
    Kept per (path, size, modification time): every document of a search asks for the same few.
    """
    path = Path(path)
    _check_suffix(path)
    try:
        stat = os.stat(path)
    except FileNotFoundError:
        raise MeshFileError("no such file") from None
    except OSError as exc:
        raise MeshFileError(f"cannot be read ({exc.strerror or exc})") from None
    vertices, triangles = _read(str(path), stat.st_size, stat.st_mtime_ns)
    return vertices, triangles


def _check_suffix(path: Path) -> None:
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise MeshFileError(f"must be an STL or OBJ file (suffix {', '.join(MESH_SUFFIXES)}), got {suffix or 'no suffix'!r}")


@functools.lru_cache(maxsize=64)
def _read(path: str, size: int, mtime_ns: int) -> tuple[np.ndarray, np.ndarray]:
    suffix = Path(path).suffix.lower()
    if os.path.isdir(path):
        raise MeshFileError("is a directory, expected a mesh file")
    if size > MAX_MESH_BYTES:
        raise MeshFileError(f"is larger than {MAX_MESH_BYTES} bytes, the most a mesh file may be")
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_MESH_BYTES + 1)
    except OSError as exc:
        raise MeshFileError(f"cannot be read ({exc.strerror or exc})") from None
    vertices, triangles = _stl(raw) if suffix == ".stl" else _obj(raw)
    if len(triangles) == 0:
        raise MeshFileError("holds no triangles")
    if not np.all(np.isfinite(vertices)):
        raise MeshFileError("holds a vertex that is not finite (nan or inf)")
    vertices.flags.writeable = False  # kept and shared: nobody may change them
    triangles.flags.writeable = False
    return vertices, triangles


def _stl(raw: bytes) -> tuple[np.ndarray, np.ndarray]:
    # A binary STL: 80-byte header, uint32 count, 50 bytes per triangle; its size says so exactly.
    # (Its header may begin with "solid" too, so the size decides, not the first word.)
    if len(raw) >= 84:
        (count,) = struct.unpack_from("<I", raw, 80)
        if len(raw) == 84 + 50 * count:
            record = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
            v = np.frombuffer(raw, dtype=record, count=count, offset=84)["v"].astype(float).reshape(-1, 3)
            return v, np.arange(len(v), dtype=np.int64).reshape(-1, 3)
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError:
        raise MeshFileError("is neither a binary STL (its size does not match its triangle count) nor ASCII STL") from None
    words = text.split()
    if not words or words[0] != "solid":
        raise MeshFileError("is neither a binary STL (its size does not match its triangle count) nor ASCII STL "
                            "(which starts with 'solid')")
    points = []
    for k, word in enumerate(words):
        if word == "vertex":
            try:
                points.append([float(x) for x in words[k + 1:k + 4]])
            except ValueError:
                raise MeshFileError(f"ASCII STL: a vertex must have 3 numbers, got {' '.join(words[k + 1:k + 4])!r}") from None
    if len(points) % 3 or any(len(p) != 3 for p in points):
        raise MeshFileError("ASCII STL: every facet must have 3 vertices")
    v = np.array(points, dtype=float).reshape(-1, 3)
    return v, np.arange(len(v), dtype=np.int64).reshape(-1, 3)


def _obj(raw: bytes) -> tuple[np.ndarray, np.ndarray]:
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise MeshFileError("is not an OBJ file (not UTF-8 text)") from None
    vertices: list[list[float]] = []
    triangles: list[tuple[int, int, int]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        words = line.split("#", 1)[0].split()
        if not words:
            continue
        if words[0] == "v":
            try:
                vertices.append([float(x) for x in words[1:4]])
            except ValueError:
                vertices.append([])
            if len(vertices[-1]) != 3:
                raise MeshFileError(f"OBJ line {number}: a vertex must have 3 numbers, got {line.strip()[:60]!r}")
        elif words[0] == "f":
            try:
                # "f 1 2 3", "f 1/1 2/2 3/3", "f 1//1 ..."; negative indices count from the end.
                index = [int(w.split("/")[0]) for w in words[1:]]
            except ValueError:
                index = []
            if len(index) < 3 or 0 in index:
                raise MeshFileError(f"OBJ line {number}: a face needs 3 or more vertex numbers (1-based), "
                                    f"got {line.strip()[:60]!r}")
            index = [i - 1 if i > 0 else len(vertices) + i for i in index]
            if min(index) < 0 or max(index) >= len(vertices):
                raise MeshFileError(f"OBJ line {number}: a face names a vertex not defined before it")
            triangles += [(index[0], index[k], index[k + 1]) for k in range(1, len(index) - 1)]  # a fan
    if not vertices:
        raise MeshFileError("is not an OBJ file (no 'v' vertex lines)")
    return np.array(vertices, dtype=float).reshape(-1, 3), np.array(triangles, dtype=np.int64).reshape(-1, 3)
