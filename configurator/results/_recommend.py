"""The recommended design: the one design of a run to build first, chosen by one rule.

The rule (:data:`RULE`, for the paper's two objectives E_x and E_tau): among the designs of the
overall front (:func:`final_front`) that reach every target within
:data:`~configurator.evaluation._evaluate.REACHED` (each target's own position error, not the
sum E_x), the least E_tau; when no design reaches every target, the least E_x. Ties go to the
lower E_x, then the lower trial number.

For other objective sets (``[objectives] minimise``, :func:`rule`): the same, with the least of
the task's first objective other than ``position_error`` in place of E_tau, ties going to the
task's objectives in its order (E_x among them where it is one), then the trial number; the
fallback (no design reaches every target) is the least E_x, then the objectives in order.
With the paper's two this is exactly the rule above.

Every reader of the recommendation uses this module: ``pareto.json``'s ``recommended``,
:meth:`configurator.Run.recommended`, the summary of ``configurator solve`` and the recording,
which opens on this design.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from ..evaluation._evaluate import REACHED
from ..objectives._registry import DEFAULT_OBJECTIVES, MEASURES
from ._records import TrialRecord, pareto_designs


def primary(objectives: Sequence[str]) -> str:
    """The objective the recommendation minimises among the designs that reach every target:
    the task's first one other than ``position_error``."""
    return next(n for n in objectives if n != "position_error")


def rule(objectives: Sequence[str] = DEFAULT_OBJECTIVES) -> str:
    """The rule in words (the module docstring), as the outputs state it."""
    label = MEASURES[primary(objectives)].label
    return (f"the least {label} among the front's designs that reach every target within {1000 * REACHED:g} mm "
            "(the least E_x when none does)")


#: The rule for the paper's two objectives.
RULE = rule()


def _objectives(rows: Sequence[TrialRecord]) -> tuple[str, ...]:
    return rows[0].objectives if rows else DEFAULT_OBJECTIVES


def _by_error(r: TrialRecord) -> tuple:
    return (r.result.e_x, *r.point, r.number)


def final_front(rows: Sequence[TrialRecord]) -> list[TrialRecord]:
    """The overall non-dominated designs of ``pareto.json`` (``overall``: non-dominated across
    joint counts), in order of E_x, then the task's objectives, then trial."""
    front = [r for r, overall in pareto_designs(rows) if overall]
    return sorted(front, key=_by_error)


def targets_reached(record: TrialRecord) -> int:
    """How many of the design's targets it reaches within ``REACHED`` [m]."""
    return sum(1 for t in record.result.targets if t.error < REACHED)


def reaches_every_target(record: TrialRecord) -> bool:
    targets = record.result.targets
    return bool(targets) and targets_reached(record) == len(targets)


def choose(front: Sequence[TrialRecord]) -> TrialRecord | None:
    """The recommended design of ``front`` (the overall front, :func:`final_front`); None for none."""
    reaching = [r for r in front if reaches_every_target(r)]
    if reaching:
        first = primary(_objectives(reaching))
        return min(reaching, key=lambda r: (r.value(first), *r.point, r.number))
    return min(front, key=_by_error, default=None)


@dataclass(frozen=True)
class Recommendation:
    """The recommended design of a run and why.

    Attributes:
        record: its trial.
        reason: the rule applied to this run, in words.
        reached: targets it reaches within ``REACHED``; targets: the task's targets.
        worst_target: 0-based index of its largest position error; worst_error: that error [m].
    """

    record: TrialRecord
    reason: str
    reached: int
    targets: int
    worst_target: int
    worst_error: float

    def to_json(self) -> dict:
        r = self.record
        others = {MEASURES[n].key: r.value(n) for n in r.objectives if MEASURES[n].key not in ("e_x", "e_tau", "joints")}
        return {"trial": r.number, "joints": r.joints, "e_x": r.result.e_x,
                "e_tau": r.result.e_tau, **others, "targets_reached": self.reached, "targets": self.targets,
                "worst_target": self.worst_target, "worst_error": self.worst_error, "reason": self.reason,
                "rule": rule(r.objectives)}


def recommend(rows: Sequence[TrialRecord]) -> Recommendation | None:
    """The recommendation of a run's finished trials (``rows``); None when nothing is feasible."""
    front = final_front(rows)
    chosen = choose(front)
    if chosen is None:
        return None
    errors = [t.error for t in chosen.result.targets]
    worst = max(range(len(errors)), key=errors.__getitem__) if errors else -1
    reaching = [r for r in front if reaches_every_target(r)]
    mm = f"{1000 * REACHED:g} mm"
    if reaching:
        others = len(reaching) - 1
        label = MEASURES[primary(chosen.objectives)].label
        reason = (f"it reaches every target within {mm} and has the least {label} of the "
                  f"{len(reaching)} front designs that do" if others else
                  f"it is the only front design that reaches every target within {mm}")
    else:
        reason = (f"no front design reaches every target within {mm}: it has the least E_x "
                  f"of the {len(front)} front designs")
    return Recommendation(chosen, reason, targets_reached(chosen), len(errors), worst,
                          errors[worst] if errors else float("nan"))
