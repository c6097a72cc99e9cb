"""A run's finished trials as the outputs see them, and its Pareto designs.

The one reading of a study that every output (pareto.json, the plot, the recommendation, the
recording) shares, in a module of its own so that they import it one way.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable

import optuna

from ..evaluation._candidate import CandidateResult
from ..evaluation._design import Design
from ..objectives._registry import DEFAULT_OBJECTIVES, LIMITS, MEASURES, Scored
from ._pareto import non_dominated
from ..search._search import ATTR_DESIGN, ATTR_MEASURES, result_of


@dataclass(frozen=True)
class TrialRecord:
    """One finished trial as the outputs see it."""

    number: int
    state: str
    design: Design | None
    result: CandidateResult | None
    params: dict[str, Any]
    rating_required: bool = False  # the task made exceeding a rated torque infeasible
    objectives: tuple[str, ...] = DEFAULT_OBJECTIVES  #: the task's, names of the objective registry
    measures: dict[str, float] = field(default_factory=dict)  #: the catalog measures the study kept
    excess: dict[str, float] = field(default_factory=dict)  #: each [limits] entry's excess (> 0: beyond it)

    @property
    def feasible(self) -> bool:
        """Feasible as the study judged it: evaluated, no overlap, within rating where required,
        within the task's limits."""
        if self.state != "COMPLETE" or self.result is None or not self.result.feasible:
            return False
        if any(v > 0.0 for v in self.excess.values()):
            return False
        return self.result.within_rating or not self.rating_required

    def value(self, name: str) -> float:
        """The measure ``name`` of the objective registry for this trial (NaN when not known)."""
        return MEASURES[name].of_candidate(Scored(self.design, self.result, stored=self.measures))

    @property
    def point(self) -> tuple[float, ...]:
        """The task's objectives, in its order."""
        return tuple(self.value(n) for n in self.objectives)

    @property
    def joints(self) -> int | None:
        return None if self.design is None else self.design.joints


def records(study: optuna.Study, within_rating: bool = False,
            objectives: tuple[str, ...] = DEFAULT_OBJECTIVES) -> list[TrialRecord]:
    """Finished trials in trial-number order; ``within_rating`` and ``objectives`` as the task's."""
    unfinished = (optuna.trial.TrialState.RUNNING, optuna.trial.TrialState.WAITING)
    out = [record_of(t, within_rating, objectives) for t in study.get_trials(deepcopy=False)
           if t.state not in unfinished]
    return sorted(out, key=lambda r: r.number)


def record_of(t: optuna.trial.FrozenTrial, within_rating: bool = False,
              objectives: tuple[str, ...] = DEFAULT_OBJECTIVES) -> TrialRecord:
    """One finished trial as the outputs see it (its limits' excesses as the search set them)."""
    design = Design.from_json(t.user_attrs[ATTR_DESIGN]) if ATTR_DESIGN in t.user_attrs else None
    result = result_of(t.user_attrs)
    excess = {k: float(v) for k, v in t.constraints.items() if k in LIMITS}
    return TrialRecord(t.number, t.state.name, design, result, dict(t.params), within_rating, tuple(objectives),
                       dict(t.user_attrs.get(ATTR_MEASURES, {})), excess)


def pareto_designs(rows: Iterable[TrialRecord]) -> list[tuple[TrialRecord, bool]]:
    """Feasible non-dominated designs of each joint count, each with whether it is overall non-dominated.

    In the task's objectives (``TrialRecord.objectives``); when ``joints`` is one of them the
    front is one front across joint counts, and every design on it is ``overall``."""
    # The same design drawn again is the same design: keep its first trial only.
    feasible, seen = [], set()
    for r in rows:
        if r.feasible and r.design.key() not in seen:
            seen.add(r.design.key())
            feasible.append(r)
    points = {r.number: r.point for r in feasible}
    one_front = bool(feasible) and "joints" in feasible[0].objectives
    overall = {feasible[i].number for i in non_dominated([points[r.number] for r in feasible])}
    chosen: list[TrialRecord] = []
    for n in sorted({r.joints for r in feasible}):
        group = [r for r in feasible if r.joints == n]
        if one_front:
            chosen += [r for r in group if r.number in overall]
        else:
            chosen += [group[i] for i in non_dominated([points[r.number] for r in group])]
    return [(r, r.number in overall) for r in sorted(chosen, key=lambda r: (r.joints, r.result.e_x))]
