"""``designs/trial-<n>.motion.csv``: a front design's motion through its targets, one row per
checked posture, for a builder and for ``configurator verify``.

Columns: ``segment`` (0 from the first stop to the second, ...), ``s`` in [0, 1] (the share of
the segment's joint-space length [rad] covered), ``joint_1`` .. ``joint_N`` [rad] and the end
effector's world position ``ee_x, ee_y, ee_z`` [m]. Every segment starts and ends at its target
postures; consecutive rows of a segment are the checked postures (no point of any part moves
more than :data:`configurator.motion.SPACING` between them).
"""

from __future__ import annotations

import csv
import io
from typing import Any

import numpy as np

from grammar import SerialChain

from ..evaluation._motion import MotionResult


def motion_csv(chain: SerialChain, motion: MotionResult) -> str:
    """The file's text for ``motion`` on ``chain``."""
    from ..motion import path_samples

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["segment", "s", *[j.name for j in chain.joints], "ee_x", "ee_y", "ee_z"])
    for k, w in enumerate(motion.waypoints):
        Q = path_samples(chain, np.asarray(w, float))
        run = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=1))])
        s = run / run[-1] if run[-1] > 0.0 else np.linspace(0.0, 1.0, Q.shape[0])
        s[-1] = 1.0
        for q, share in zip(Q, s):
            writer.writerow([k, repr(float(share)), *map(repr, map(float, q)),
                             *map(repr, map(float, chain.T_world_ee(q)[:3, 3]))])
    return buffer.getvalue()


def motion_json(motion: MotionResult, path: str) -> dict[str, Any]:
    """pareto.json's ``motion`` of a design: its file, joint-space length [rad], least clearance
    along it [m] (null when nothing can collide), the stops and how many segments were planned."""
    clearance = motion.clearance if np.isfinite(motion.clearance) else None
    return {"file": path, "length": motion.length, "clearance": clearance, "stops": list(motion.stops),
            "planned_segments": motion.planned}
