"""Motion between a task's ordered targets (``[motion]``): dense collision checks along
joint-space segments (:mod:`._segment`) and a small planner over them (:mod:`._plan`).

A stage between kinematics and evaluation: it knows the grammar's collision model and numpy,
nothing of the IK, Optuna or the outputs.
"""

from ._plan import MotionPlan, PlanOptions, plan_motion
from ._segment import SPACING, SegmentCheck, joint_radii, path_samples, segment_samples

__all__ = ["SPACING", "MotionPlan", "PlanOptions", "SegmentCheck", "joint_radii", "path_samples", "plan_motion",
           "segment_samples"]
