"""Reading a recording back for the tests: rows per entity and time, the blueprint's rows, and
a brute-force Pareto front to compare against."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

from rerun.chunk import RrdReader

TRIAL = "trial"  # configurator.recording's ``trial`` timeline, named here so this module imports nothing of ours


def read_rows(path: Path, timeline: str = TRIAL) -> dict[str, dict[int | None, list[dict[str, Any]]]]:
    """entity -> time on ``timeline`` (None for static) -> its rows, each {component: value} as
    Python lists; rows of chunks without that timeline are left out."""
    store = RrdReader(path).stream().collect()
    out: dict[str, dict[int | None, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for chunk in store.stream().to_chunks():
        if not chunk.is_static and timeline not in chunk.timeline_names:
            continue
        table = chunk.to_record_batch().to_pydict()
        names = [n for n in table if n != "rerun.controls.RowId" and n not in chunk.timeline_names]
        for i in range(chunk.num_rows):
            time = None if chunk.is_static else table[timeline][i]
            out[chunk.entity_path.lstrip("/")][time].append({n: table[n][i] for n in names if table[n][i] is not None})
    return out

def one(rows: dict, entity: str, trial: int) -> dict[str, Any]:
    found = rows[entity].get(trial, [])
    assert len(found) == 1, f"{entity} at trial {trial}: {len(found)} rows"
    return found[0]

def blueprint_rows(path: Path, entity: str) -> list[tuple[bool, dict[str, Any]]]:
    reader = RrdReader(path)
    (store,) = reader.blueprints()
    out = []
    for chunk in reader.stream(store=store).to_chunks():
        if chunk.entity_path == entity:
            batch = chunk.to_record_batch()
            names = [n for n in batch.schema.names if not n.startswith("rerun.controls") and n not in chunk.timeline_names]
            out.append((chunk.is_static, {n: batch.column(n).to_pylist()[-1] for n in names}))
    return out

def brute_front(points: dict[int, tuple[float, float]]) -> list[int]:
    """Trials no other point dominates, by comparing every pair; in (E_x, E_tau, trial) order."""
    def dominated(a: tuple[float, float]) -> bool:
        return any(b[0] <= a[0] and b[1] <= a[1] and b != a for b in points.values())
    return sorted((n for n, p in points.items() if not dominated(p)), key=lambda n: (*points[n], n))
