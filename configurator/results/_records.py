"""A run's finished trials as the outputs see them, and its Pareto designs.

The one reading of a study that every output (pareto.json, the plot, the recommendation, the
recording) shares, in a module of its own so that they import it one way.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable

import optuna

from ..evaluation._candidate import CandidateResult
from ..evaluation._design import Design
from ._pareto import non_dominated
from ..search._search import ATTR_DESIGN, result_of


@dataclass(frozen=True)
class TrialRecord:
    """One finished trial as the outputs see it."""

    number: int
    state: str
    design: Design | None
    result: CandidateResult | None
    params: dict[str, Any]
    rating_required: bool = False  # the task made exceeding a rated torque infeasible

    @property
    def feasible(self) -> bool:
        """Feasible as the study judged it: evaluated, no overlap, within rating where required."""
        if self.state != "COMPLETE" or self.result is None or not self.result.feasible:
            return False
        return self.result.within_rating or not self.rating_required

    @property
    def joints(self) -> int | None:
        return None if self.design is None else self.design.joints


def records(study: optuna.Study, within_rating: bool = False) -> list[TrialRecord]:
    """Finished trials in trial-number order; ``within_rating`` as the task's search setting."""
    unfinished = (optuna.trial.TrialState.RUNNING, optuna.trial.TrialState.WAITING)
    out = [record_of(t, within_rating) for t in study.get_trials(deepcopy=False) if t.state not in unfinished]
    return sorted(out, key=lambda r: r.number)


def record_of(t: optuna.trial.FrozenTrial, within_rating: bool = False) -> TrialRecord:
    """One finished trial as the outputs see it."""
    design = Design.from_json(t.user_attrs[ATTR_DESIGN]) if ATTR_DESIGN in t.user_attrs else None
    result = result_of(t.user_attrs)
    return TrialRecord(t.number, t.state.name, design, result, dict(t.params), within_rating)


def pareto_designs(rows: Iterable[TrialRecord]) -> list[tuple[TrialRecord, bool]]:
    """Feasible non-dominated designs of each joint count, each with whether it is overall non-dominated."""
    # The same design drawn again is the same design: keep its first trial only.
    feasible, seen = [], set()
    for r in rows:
        if r.feasible and r.design.key() not in seen:
            seen.add(r.design.key())
            feasible.append(r)
    chosen: list[TrialRecord] = []
    for n in sorted({r.joints for r in feasible}):
        group = [r for r in feasible if r.joints == n]
        chosen += [group[i] for i in non_dominated([(r.result.e_x, r.result.e_tau) for r in group])]
    overall = {feasible[i].number for i in non_dominated([(r.result.e_x, r.result.e_tau) for r in feasible])}
    return [(r, r.number in overall) for r in sorted(chosen, key=lambda r: (r.joints, r.result.e_x))]
