"""The recorded study the recording and viewer tests read: an in-memory Optuna study whose trials
carry what the search stores (the design and ``evaluate_design``'s result): feasible designs of
2 and 3 joints, an overlapping 4-joint design, a design that does not derive (a failed trial)
and a failed trial without attributes. Made once per session, written by ``record_run``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import optuna
import pytest

from configurator.evaluation._candidate import evaluate_design
from configurator.evaluation._design import Design
from configurator.recording import _recording as R
from configurator.search._search import ATTR_DESIGN, ATTR_RESULT
from configurator.task._task import load_task
from grammar import Derivation, Grammar, check_overlaps, derive, load_catalog
from rrdkit import read_rows

TASK = """
name = "rec"
catalog = "actuator_module"
[base]
x = [-0.3, 0.0]
y = [-0.2, 0.2]
z = [0.0, 0.0]
[search]
joints = [2, 3]
trials = 10
[payload]
mass = 0.2
[[targets]]
position = [0.25, 0.0, 0.30]
[[targets]]
position = [0.20, 0.10, 0.25]
[[targets]]
position = [0.15, -0.10, 0.35]
"""

@pytest.fixture(scope="session")
def setup(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    folder = tmp_path_factory.mktemp("task")
    (folder / "rec.toml").write_text(TASK)
    task = load_task(folder / "rec.toml")
    grammar = Grammar(load_catalog(task.catalog_path))
    rng = np.random.default_rng(7)
    base = (-0.2, 0.05, 0.0)

    def overlapping(joints: int) -> Derivation:
        for _ in range(5000):
            d = grammar.random(rng, joints)
            if check_overlaps(derive(grammar, d, base)).violation > 0.0:
                return d
        raise AssertionError("no overlapping design found")

    designs: list[Design | None] = [
        Design(grammar.random(rng, 3), base),
        Design(overlapping(4), base),  # many parts ...
        Design(grammar.random(rng, 2), (-0.1, -0.1, 0.0)),  # ... then fewer
        Design(Derivation(grammar.bases[0], ("no_such_link",), (None,)), base),  # does not derive
        None,  # failed before the design was recorded
        Design(grammar.random(rng, 3), (-0.25, 0.1, 0.0)),
    ]
    study = optuna.create_study(directions=["minimize", "minimize"])
    results = {}
    for number, design in enumerate(designs):
        if design is None:
            study.add_trial(optuna.trial.create_trial(state=optuna.trial.TrialState.FAIL))
            continue
        result = evaluate_design(grammar, task, design)
        results[number] = result
        attrs = {ATTR_DESIGN: design.to_json(), ATTR_RESULT: result.to_json()}
        if result.ok:
            trial = optuna.trial.create_trial(values=[result.e_x, result.e_tau], user_attrs=attrs)
        else:
            trial = optuna.trial.create_trial(state=optuna.trial.TrialState.FAIL, user_attrs=attrs)
        study.add_trial(trial)
    assert results[1].violation > 0.0 and not results[1].targets
    assert not results[3].ok and results[3].reason
    assert all(results[k].feasible and results[k].targets for k in (0, 2, 5))
    run = tmp_path_factory.mktemp("run")
    path = R.record_run(run, task, grammar, study)
    return {"task": task, "grammar": grammar, "study": study, "designs": designs, "results": results,
            "run": run, "path": path, "rows": read_rows(path)}
