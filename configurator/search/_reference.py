"""The evaluation check: a study's first trials evaluated again by the code that resumes it.

A resumed study reuses its results (the sampler learns from them, the cache skips designs it
has seen) and its front mixes old and new trials, so they are only worth keeping when today's
code computes the same numbers. A hand-kept version number was not bumped by two commits that
changed the results (issue 26); this checks the behaviour instead: the first
:data:`REFERENCE_TRIALS` trials that evaluated a design of their own (their parameters, design
and whole result are in the study already) are replayed: the parameters give the proposal again
(same parameter names and distributions, same proposal key), the refinement (when the trial had
one) gives the same design, and the evaluation of that design gives the same result, every
number of it (objectives, per-target postures, reached points, torques, clearance, overlaps).

Numbers agree within :data:`RELATIVE` of their size plus :data:`ABSOLUTE` (compiled code may
differ in the last digits on another host; the objectives are kept to 1e-9 anyway); strings,
flags and counts exactly.
"""

from __future__ import annotations

import json
import math
from typing import Any, Iterator

from optuna.trial import FixedTrial, FrozenTrial, TrialState

from grammar import Grammar

from ..evaluation._candidate import evaluate_design, refine_design
from ..evaluation._design import Design
from ..task._task import Task
from ._fingerprint import FingerprintMismatch
from ._attrs import ATTR_DESIGN, ATTR_DUPLICATE, ATTR_PROPOSAL, ATTR_RESULT
from ._search import result_of
from ._space import DesignSpace

#: Trials evaluated again on every resume (each costs one evaluation, two with the refinement).
REFERENCE_TRIALS = 3
#: Agreement of a number [-] and its floor (in the number's unit: m, rad, N m).
RELATIVE, ABSOLUTE = 1e-6, 1e-9
#: Parameters that exist only when the search proposes the base position and lengths itself.
_CONTINUOUS = ("base_x", "base_y", "base_z", "length_")


class EvaluationChanged(FingerprintMismatch):
    """The current code evaluates a study's reference trials differently than when they ran."""


def reference_trials(trials: list[FrozenTrial], count: int = REFERENCE_TRIALS) -> list[FrozenTrial]:
    """The first ``count`` finished trials (by number) that evaluated a design of their own."""
    own = [t for t in trials
           if t.state in (TrialState.COMPLETE, TrialState.FAIL) and ATTR_DESIGN in t.user_attrs
           and ATTR_RESULT in t.user_attrs and not t.user_attrs.get(ATTR_DUPLICATE)]
    return sorted(own, key=lambda t: t.number)[:count]


def check_evaluation(task: Task, trials: list[FrozenTrial], where: str, grammar: Grammar | None = None) -> None:
    """Raise :class:`EvaluationChanged` (one line naming ``where``, the trial and the number that
    moved) when the current code does not reproduce the reference trials among ``trials``."""
    references = reference_trials(trials)
    if not references:
        return
    if grammar is None:
        grammar = Grammar(task.catalog)
    for trial in references:
        moved = _replay(grammar, task, trial)
        if moved is not None:
            raise EvaluationChanged(
                f"{where}: the evaluation changed since this study was made (trial {trial.number}: {moved}): "
                "--new or another --out")


def _replay(grammar: Grammar, task: Task, trial: FrozenTrial) -> str | None:
    """What the current code computes differently for ``trial``, or None."""
    design = Design.from_json(trial.user_attrs[ATTR_DESIGN])
    if trial.params:
        refine = "torque_weight" in trial.params
        continuous = not refine or any(name.startswith(_CONTINUOUS) for name in trial.params)
        space = DesignSpace(grammar, task, refine=refine, propose_continuous=continuous)
        fixed = FixedTrial(dict(trial.params), trial.number)
        try:
            proposal, weight = space.suggest(fixed)
        except ValueError as exc:  # a parameter the space asks for is not in the trial
            return f"its parameters no longer make a design ({exc})"
        if fixed.distributions != trial.distributions:
            names = sorted(n for n in set(fixed.distributions) | set(trial.distributions)
                           if fixed.distributions.get(n) != trial.distributions.get(n))
            return f"the search space changed (parameters {', '.join(names)})"
        key = proposal.key() if weight is None else f"{proposal.key()}|{weight:.3g}"
        if ATTR_PROPOSAL in trial.user_attrs and trial.user_attrs[ATTR_PROPOSAL] != key:
            return f"its parameters now propose {key}, not {trial.user_attrs[ATTR_PROPOSAL]}"
        made = proposal if weight is None else refine_design(grammar, task, proposal, weight)
        moved = first_difference(design.to_json(), made.to_json(), "design")
        if moved is not None:
            return moved + (" (the refinement)" if weight is not None else "")
    stored = result_of(trial.user_attrs)  # not None: reference_trials keeps trials with a result
    return first_difference(stored.to_json(), evaluate_design(grammar, task, design).to_json(), "result")


def first_difference(old: Any, new: Any, path: str) -> str | None:
    """The first place where two JSON-like values differ beyond the tolerance, said in words."""
    for where, a, b in _leaves(_plain(old), _plain(new), path):
        if not _agree(a, b):
            return f"{where} was {_show(a)}, now {_show(b)}"
    return None


def _plain(value: Any) -> Any:
    """As the study stores it: tuples as lists, NaN as NaN, through JSON."""
    return json.loads(json.dumps(value))


def _leaves(a: Any, b: Any, path: str) -> Iterator[tuple[str, Any, Any]]:
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            yield from _leaves(a.get(key, _MISSING), b.get(key, _MISSING), f"{path}.{key}")
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            yield f"{path} (length)", len(a), len(b)
            return
        for k, (x, y) in enumerate(zip(a, b)):
            yield from _leaves(x, y, f"{path}[{k}]")
    else:
        yield path, a, b


class _Missing:
    def __repr__(self) -> str:
        return "missing"


_MISSING = _Missing()


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _agree(a: Any, b: Any) -> bool:
    if _number(a) and _number(b):
        a, b = float(a), float(b)
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        if math.isinf(a) or math.isinf(b):
            return a == b
        return abs(a - b) <= RELATIVE * max(abs(a), abs(b)) + ABSOLUTE
    return type(a) is type(b) and a == b


def _show(x: Any) -> str:
    return f"{x:.10g}" if _number(x) else repr(x)
