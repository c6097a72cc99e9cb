"""End-effector targets: what a task asks and what the IK solves for. No heavy imports here."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Target:
    """One end-effector target in the world frame.

    Attributes:
        position: (3,) [m].
        rotation: optional (3, 3) R_world_ee to reach.
        axis: optional (3,) unit vector the end effector's z axis (the tool axis) should point along.
    """

    position: np.ndarray
    rotation: np.ndarray | None = None
    axis: np.ndarray | None = None
