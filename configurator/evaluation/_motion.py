"""The motion constraint of a candidate whose task has ``[motion]``: plan through its target
postures in visiting order (:mod:`configurator.motion`) and summarise what the outputs need."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from grammar import PostureCheck


@dataclass(frozen=True)
class MotionResult:
    """A candidate's motion through its targets.

    Attributes:
        violation: [m] 0 when every segment is collision-free, else the summed deepest
            penetration along the straight interpolation of each segment nothing free was
            found for (the ``motion`` constraint).
        length: [rad] joint-space length of the motion (sum of ||dq|| over its edges).
        clearance: [m] least signed distance plus allowance over every checked posture along
            the motion (NaN when blocked, inf when nothing can collide).
        planned: segments the planner made (the straight interpolation collided).
        waypoints: per segment the postures [rad] it passes straight between, ends included;
            the checked samples follow from them (:meth:`configurator.motion.SegmentCheck.samples`).
        stops: the target index at each segment boundary, in visiting order.
    """

    violation: float
    length: float
    clearance: float
    planned: int
    waypoints: tuple[tuple[tuple[float, ...], ...], ...]
    stops: tuple[int, ...]

    @property
    def ok(self) -> bool:
        return self.violation <= 0.0

    def to_json(self) -> dict[str, Any]:
        return {"violation": self.violation, "length": self.length,
                "clearance": self.clearance if np.isfinite(self.clearance) else None,
                "planned": self.planned, "stops": list(self.stops),
                "waypoints": [[list(q) for q in w] for w in self.waypoints]}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> "MotionResult":
        clearance = data.get("clearance")
        return cls(float(data["violation"]), float(data["length"]),
                   float("nan") if clearance is None else float(clearance), int(data["planned"]),
                   tuple(tuple(tuple(float(v) for v in q) for q in w) for w in data["waypoints"]),
                   tuple(int(k) for k in data["stops"]))


def samples(check: PostureCheck, waypoints: tuple[tuple[tuple[float, ...], ...], ...]) -> list[np.ndarray]:
    """Per segment the (P, N) checked postures [rad] along its waypoints, ends included."""
    from ..motion import path_samples

    return [path_samples(check.chain, np.asarray(w, float)) for w in waypoints]


def motion_of(check: PostureCheck, q: np.ndarray, stops: tuple[int, ...]) -> MotionResult:
    """Plan the motion through the postures ``q`` (T, N) [rad] at ``stops`` (target indices)."""
    from ..motion import SegmentCheck, plan_motion

    plan = plan_motion(SegmentCheck(check), np.asarray(q, float)[list(stops)])
    waypoints = tuple(tuple(tuple(map(float, p)) for p in w) for w in plan.waypoints)
    clearance = float("nan")
    if plan.ok:
        clearance = min((float(np.min(check.clearance(Q))) for Q in samples(check, waypoints)), default=float("inf"))
    return MotionResult(plan.violation, plan.length, clearance, int(np.sum(plan.planned)), waypoints, stops)
