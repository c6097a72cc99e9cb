"""Simple visual meshes of a catalog's parts, made from the parts' own boxes, as binary STL.

    .venv/bin/python tools/make_meshes.py [catalogs/actuator_module.toml] [--out catalogs/meshes]

Every mesh stays inside its part's collision boxes (the visual must not show a part smaller or
larger than the one the collision rule checks), and is written in millimetres, as CAD exports
are: the catalog names each with ``scale = 0.001``. Shapes, per kind:

- module: the housing box with rounded vertical edges, and a horn (a disc) at each shaft end
  (each mount away from the joint axis), the housing set back by the horn's thickness there;
- attachment and base mount: each box a plate (extruded along its thinnest edge) with rounded
  corners; a plate beside the shaft axis (the attachment's origin) whose end reaches exactly
  one half-width past the axis gets a round end about the axis, as a bracket's side plate has.

The catalog is read as plain TOML (it may name the meshes before they exist). The output is the
same for the same catalog: no time stamp, fixed segment counts.
"""

from __future__ import annotations

import argparse
import struct
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
MM = 1000.0  # file units per metre
SEGMENTS = 8  # per quarter circle
CORNER = 0.006  # [m] corner radius of housings and plates
HORN_RADIUS, HORN_THICKNESS = 0.02, 0.002  # [m]


def arc(centre: np.ndarray, radius: float, start: float, stop: float, n: int) -> np.ndarray:
    t = np.linspace(start, stop, n + 1)
    return centre + radius * np.stack([np.cos(t), np.sin(t)], axis=1)


def rounded_rectangle(lo: np.ndarray, hi: np.ndarray, radius: float) -> np.ndarray:
    """A convex outline (counter-clockwise) of the rectangle lo..hi with rounded corners."""
    r = min(radius, 0.49 * float(np.min(hi - lo)))
    corners = [(hi - r, 0.0), (np.array([lo[0] + r, hi[1] - r]), 0.5), (lo + r, 1.0), (np.array([hi[0] - r, lo[1] + r]), 1.5)]
    return np.vstack([arc(c, r, a * np.pi, (a + 0.5) * np.pi, SEGMENTS) for c, a in corners])


def round_ended(lo: np.ndarray, hi: np.ndarray, radius: float) -> np.ndarray:
    """The rectangle lo..hi whose low end (in the second coordinate) is a half circle of its
    half-width about (its centre, lo + half-width), top corners rounded by ``radius``."""
    half = 0.5 * (hi[0] - lo[0])
    centre = np.array([0.5 * (lo[0] + hi[0]), lo[1] + half])
    r = min(radius, 0.49 * float(hi[1] - centre[1]))
    top = [arc(np.array([hi[0] - r, hi[1] - r]), r, 0.0, 0.5 * np.pi, SEGMENTS),
           arc(np.array([lo[0] + r, hi[1] - r]), r, 0.5 * np.pi, np.pi, SEGMENTS)]
    return np.vstack(top + [arc(centre, half, np.pi, 2.0 * np.pi, 4 * SEGMENTS)])


def circle(centre: np.ndarray, radius: float) -> np.ndarray:
    return arc(centre, radius, 0.0, 2.0 * np.pi, 4 * SEGMENTS)[:-1]


def prism(outline: np.ndarray, axes: tuple[int, int, int], low: float, high: float) -> np.ndarray:
    """(m, 3, 3) outward triangles of a convex ``outline`` (in coordinates ``axes[0], axes[1]``)
    extruded from ``low`` to ``high`` along ``axes[2]``."""
    n = len(outline)
    centre = outline.mean(axis=0)

    def point(p2: np.ndarray, h: float) -> np.ndarray:
        p = np.zeros(3)
        p[axes[0]], p[axes[1]], p[axes[2]] = p2[0], p2[1], h
        return p

    triangles = []
    for k in range(n):
        a, b = outline[k], outline[(k + 1) % n]
        triangles += [(point(a, low), point(b, low), point(b, high)), (point(a, low), point(b, high), point(a, high))]
        triangles += [(point(centre, low), point(b, low), point(a, low)), (point(centre, high), point(a, high), point(b, high))]
    tri = np.array(triangles)
    # Outward: each face's normal points away from the prism's centre (the prism is convex).
    middle = point(centre, 0.5 * (low + high))
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", normal, tri.mean(axis=1) - middle) < 0.0
    tri[flip] = tri[flip][:, ::-1]
    return tri


def plate(size: np.ndarray, centre: np.ndarray, round_about_origin: bool) -> np.ndarray:
    """One box as a plate: its outline in the plane of its two longest edges, extruded along the
    thinnest; round-ended about the part's origin when it is a side plate of a bracket."""
    thin = int(np.argmin(size))
    a, b = [k for k in range(3) if k != thin]
    if size[a] > size[b]:
        a, b = b, a  # b: the plate's length
    lo, hi = centre - 0.5 * size, centre + 0.5 * size
    low_end_at_axis = abs(lo[b] + 0.5 * size[a]) < 1e-9 and abs(centre[a]) < 1e-9
    if round_about_origin and low_end_at_axis:
        outline = round_ended(np.array([lo[a], lo[b]]), np.array([hi[a], hi[b]]), CORNER)
    else:
        outline = rounded_rectangle(np.array([lo[a], lo[b]]), np.array([hi[a], hi[b]]), CORNER)
    return prism(outline, (a, b, thin), lo[thin], hi[thin])


def module_mesh(entry: dict) -> np.ndarray:
    """The housing (its first box) with rounded vertical edges and a horn at each shaft end."""
    size, centre = np.array(entry["boxes"][0]["size"], float), np.array(entry["boxes"][0].get("xyz", [0, 0, 0]), float)
    lo, hi = centre - 0.5 * size, centre + 0.5 * size
    joint = np.array(entry["joint"].get("xyz", [0, 0, 0]), float)
    horns = []
    for mount in entry["mounts"].values():
        offset = np.array(mount.get("xyz", [0, 0, 0]), float)
        if not offset.any():
            continue
        axis = int(np.argmax(np.abs(offset)))
        end = joint[axis] + offset[axis]
        inner = end - np.sign(offset[axis]) * HORN_THICKNESS
        if offset[axis] > 0:
            hi[axis] = min(hi[axis], inner)
        else:
            lo[axis] = max(lo[axis], inner)
        a, b = [k for k in range(3) if k != axis]
        horns.append(prism(circle(np.array([joint[a], joint[b]]), HORN_RADIUS), (a, b, axis), min(inner, end), max(inner, end)))
    body = prism(rounded_rectangle(lo[:2], hi[:2], CORNER), (0, 1, 2), lo[2], hi[2])
    return np.concatenate([body, *horns])


def part_mesh(entry: dict, bracket: bool) -> np.ndarray:
    return np.concatenate([plate(np.array(b["size"], float), np.array(b.get("xyz", [0, 0, 0]), float), bracket)
                           for b in entry["boxes"]])


def write_stl(path: Path, triangles: np.ndarray, name: str) -> None:
    """Binary STL in millimetres (80-byte header, count, 50 bytes per triangle)."""
    tri = np.asarray(triangles, float) * MM
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-30)
    record = np.zeros(len(tri), dtype=[("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    record["normal"], record["v"] = normal, tri
    header = f"configurator tools/make_meshes.py: {name}, mm".encode()[:80].ljust(80, b" ")
    path.write_bytes(header + struct.pack("<I", len(tri)) + record.tobytes())


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("catalog", nargs="?", default=str(ROOT / "catalogs" / "actuator_module.toml"))
    parser.add_argument("--out", default=str(ROOT / "catalogs" / "meshes"))
    args = parser.parse_args(argv)
    data = tomllib.loads(Path(args.catalog).read_text())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    made = [(m["id"], module_mesh(m)) for m in data.get("modules", [])]
    made += [(a["id"], part_mesh(a, bracket=True)) for a in data.get("attachments", []) if "length" not in a]
    made += [(f"base_{b['id']}", part_mesh(b, bracket=False)) for b in data.get("base_mounts", [])]
    for name, triangles in made:
        path = out / f"{name}.stl"
        write_stl(path, triangles, name)
        print(f"{path}: {len(triangles)} triangles, {path.stat().st_size} bytes")


if __name__ == "__main__":
    main()
