"""The recommended design: the one design of a run to build first, chosen by one rule.

The rule (:data:`RULE`, for the paper's two objectives E_x and E_tau): among the designs of the
overall front (:func:`final_front`) that reach every target within
:data:`~configurator.evaluation._evaluate.REACHED` (each target's own position error, not the
sum E_x), the least E_tau; when no design reaches every target, the least E_x. Ties go to the
lower E_x, then the lower trial number.

Every reader of the recommendation uses this module: ``pareto.json``'s ``recommended``,
:meth:`configurator.Run.recommended`, the summary of ``configurator solve`` and the recording,
which opens on this design.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from ..evaluation._evaluate import REACHED
from ._records import TrialRecord, pareto_designs

#: The rule in words (the module docstring), as the outputs state it.
RULE = (f"the least E_tau among the front's designs that reach every target within {1000 * REACHED:g} mm "
        "(the least E_x when none does)")


def final_front(rows: Sequence[TrialRecord]) -> list[TrialRecord]:
    """The overall non-dominated designs of ``pareto.json`` (``overall``: non-dominated across
    joint counts), in order of E_x, then E_tau, then trial."""
    front = [r for r, overall in pareto_designs(rows) if overall]
    return sorted(front, key=lambda r: (r.result.e_x, r.result.e_tau, r.number))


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
        return min(reaching, key=lambda r: (r.result.e_tau, r.result.e_x, r.number))
    return min(front, key=lambda r: (r.result.e_x, r.result.e_tau, r.number), default=None)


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
        return {"trial": self.record.number, "joints": self.record.joints, "e_x": self.record.result.e_x,
                "e_tau": self.record.result.e_tau, "targets_reached": self.reached, "targets": self.targets,
                "worst_target": self.worst_target, "worst_error": self.worst_error, "reason": self.reason,
                "rule": RULE}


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
        reason = (f"it reaches every target within {mm} and has the least E_tau of the "
                  f"{len(reaching)} front designs that do" if others else
                  f"it is the only front design that reaches every target within {mm}")
    else:
        reason = (f"no front design reaches every target within {mm}: it has the least E_x "
                  f"of the {len(front)} front designs")
    return Recommendation(chosen, reason, targets_reached(chosen), len(errors), worst,
                          errors[worst] if errors else float("nan"))
