"""Warnings about targets, one line each: before a search, targets no design of the catalog can
reach; after it, targets no design of the front reaches. A warning never stops a run.

- Out of reach: the target is farther from every point of the base box than the longest chain
  the catalog builds with the task's joint counts (``grammar._reach.reach_bound``, an upper
  bound from the parts' geometry).
- Below the mounting surface: the target lies below the task's surface for every allowed base
  position and base mount (``Environment.surface_height``, the rule the collision check uses),
  where no part but the base mount may go.
- Not reached: no design of the front (``pareto.json``) reaches the target within
  :data:`~configurator.evaluation._evaluate.REACHED`, the tolerance of the recommendation.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from grammar import Derivation, Grammar, derive
from grammar._reach import reach_bound

from ..evaluation._evaluate import REACHED
from ..task._task import Task
from ._records import TrialRecord, pareto_designs


def target_label(k: int, position: Sequence[float]) -> str:
    """How the outputs name target ``k`` (0-based): "target <k + 1> at (x, y, z) m"."""
    return f"target {k + 1} at ({', '.join(f'{v:g}' for v in position)}) m"


def lowest_surface(task: Task, grammar: Grammar) -> float | None:
    """World z [m] of the lowest mounting surface any allowed design stands on; None without one."""
    env = task.environment
    if env.surface is None:
        return None
    low = tuple(lo for lo, _ in task.base_ranges)  # the surface height depends on the base z only
    heights = []
    for base in grammar.catalog.base_mounts:
        # The base mount alone decides the surface: any one-joint robot on it will do.
        ends = grammar.choices_after(base.module, True)
        if not ends:
            continue
        span = grammar.attachment_of(ends[0]).length
        derivation = Derivation(base.id, (ends[0],), (None if span is None else span[0],))
        heights.append(env.surface_height(derive(grammar, derivation, low).chain()))
    return min((h for h in heights if h is not None), default=None)


def task_warnings(task: Task, grammar: Grammar) -> list[str]:
    """Targets no design of the catalog can reach (out of reach, below the surface)."""
    lines = []
    reach = reach_bound(grammar, task.joints)
    lo, hi = (np.array([r[i] for r in task.base_ranges], dtype=float) for i in (0, 1))
    counts = ", ".join(map(str, task.joints))
    for k, target in enumerate(task.targets):
        p = np.asarray(target.position, dtype=float)
        gap = float(np.linalg.norm(p - np.clip(p, lo, hi)))
        if np.isfinite(reach) and gap > reach:  # -inf: the catalog builds no such robot (the search says so)
            lines.append(f"{target_label(k, p)} is {gap:.3g} m from the base box, farther than any robot of the "
                         f"catalog with {counts} joints reaches ({reach:.3g} m at most): no design can reach it")
    surface = lowest_surface(task, grammar)
    if surface is not None:
        rule = "the base mount's underside" if isinstance(task.environment.surface, str) else "[environment] surface"
        for k, target in enumerate(task.targets):
            z = float(target.position[2])
            if z < surface:
                lines.append(f"{target_label(k, target.position)} lies below the mounting surface (z = {surface:.3g} m at "
                             f"the lowest, {rule}), where no part but the base mount may go: no design can reach it")
    return lines


def front_warnings(task: Task, rows: Sequence[TrialRecord]) -> list[str]:
    """Targets that no design of the front reaches within ``REACHED``, with the least error."""
    front = [r for r, _ in pareto_designs(rows)]
    mm = f"{1000 * REACHED:g} mm"
    if not front:
        return [f"no feasible design in {len(rows)} trials: no target is reached"]
    lines = []
    for k, target in enumerate(task.targets):
        best = min(front, key=lambda r: (r.result.targets[k].error, r.number))
        error = best.result.targets[k].error
        if not error < REACHED:
            lines.append(f"{target_label(k, target.position)}: no design on the front reaches it within {mm}; "
                         f"the least error is {error:.3g} m (trial {best.number})")
    return lines
