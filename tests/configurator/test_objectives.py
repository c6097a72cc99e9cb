"""The objective registry, the task's [objectives] and [limits], prices, and fronts in more than
two dimensions: numbers checked against pinocchio (mass), hand sums (price), brute force (fronts,
hypervolume) and the study itself (constraints)."""

from __future__ import annotations

import csv
import itertools
import json
import shutil
from pathlib import Path

import numpy as np
import optuna
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from configurator.cli._cli import main
from configurator.evaluation._design import Design
from configurator.objectives._registry import DEFAULT_OBJECTIVES, LIMITS, MEASURES, Scored, parts_of, robot_mass
from configurator.results._pareto import hypervolume, non_dominated
from configurator.search._fingerprint import run_fingerprint
from configurator.task._task import load_task
from configurator.task._task import task_from_dict as cf_task_from_dict
from grammar import Grammar, derive, expand_xacro, load_catalog, xacro_document

from testkit import assert_bad_task_refused

ROOT = Path(__file__).resolve().parents[2]
PRICED = ROOT / "catalogs" / "actuator_module_example_prices.toml"


def _brute_front(points: np.ndarray) -> list[int]:
    return [i for i, p in enumerate(points)
            if not any(np.all(q <= p) and np.any(q < p) for j, q in enumerate(points) if j != i)]


def _brute_hypervolume(points: np.ndarray, ref: np.ndarray) -> float:
    """Exact: the grid of every coordinate and the reference; a cell counts when a point is at or
    below its lower corner in every objective."""
    pts = points[np.all(points < ref, axis=1)]
    axes = [np.unique(np.append(pts[:, k], ref[k])) for k in range(len(ref))]
    total = 0.0
    for cell in itertools.product(*[range(len(a) - 1) for a in axes]):
        low = np.array([axes[k][i] for k, i in enumerate(cell)])
        high = np.array([axes[k][i + 1] for k, i in enumerate(cell)])
        if len(pts) and np.any(np.all(pts <= low, axis=1)):
            total += float(np.prod(high - low))
    return total


@settings(max_examples=150, deadline=None, derandomize=True)
@given(st.integers(2, 5).flatmap(lambda d: st.lists(st.tuples(*[st.integers(0, 4)] * d), min_size=1, max_size=12)))
def test_fronts_and_hypervolume_in_any_dimension_equal_brute_force(raw: list[tuple[int, ...]]) -> None:
    points = np.array(raw, dtype=float)
    assert non_dominated(points) == _brute_front(points)
    ref = np.full(points.shape[1], 4.5)
    assert hypervolume(points, ref) == pytest.approx(_brute_hypervolume(points, ref), abs=1e-12)


def test_hypervolume_of_one_box_and_of_a_staircase_in_3d() -> None:
    assert hypervolume([(1.0, 2.0, 3.0)], (2.0, 4.0, 7.0)) == pytest.approx(1.0 * 2.0 * 4.0)
    # Boxes [0,2]x[1,2]x[1,2] (2) and [1,2]x[0,2]x[0,2] (4) overlap in [1,2]x[1,2]x[1,2] (1).
    assert hypervolume([(0.0, 1.0, 1.0), (1.0, 0.0, 0.0)], (2.0, 2.0, 2.0)) == pytest.approx(2.0 + 4.0 - 1.0)


def test_mass_and_price_of_a_design_against_pinocchio_and_a_hand_sum() -> None:
    catalog = load_catalog(PRICED)
    grammar = Grammar(catalog)
    derivation = grammar.random(np.random.default_rng(4), 3)
    design = Design(derivation, (0.0, 0.0, 0.0))
    assembly = derive(grammar, derivation, design.base_xyz)
    model = pin.buildModelFromXML(expand_xacro(xacro_document(assembly, 0.7)))
    urdf_mass = sum(inertia.mass for inertia in model.inertias) - 0.7
    assert robot_mass(assembly) == pytest.approx(urdf_mass, abs=1e-12)
    parts = parts_of(grammar, design)
    assert parts[("module", "actuator_module")] == 3 and sum(n for (k, _), n in parts.items() if k == "base_mount") == 1
    attachments = [grammar.attachment_of(link).id for link in derivation.links]
    hand = 480 * 3 + {"upright": 60, "side": 45}[derivation.base] + sum(
        {"attachment_1": 35, "attachment_2_straight_60": 25, "attachment_2_straight_100": 30,
         "attachment_2_straight_150": 38, "attachment_2_elbow_70": 32, "attachment_2_elbow_110": 40,
         "attachment_2_elbow_160": 50}[a] for a in attachments)
    scored = Scored(design, None, grammar)
    assert MEASURES["price"].of_candidate(scored) == hand
    assert MEASURES["mass"].of_candidate(scored) == pytest.approx(urdf_mass, abs=1e-12)
    assert MEASURES["joints"].of_candidate(scored) == 3.0


def test_limit_excess_is_signed_distance_to_the_bound() -> None:
    assert LIMITS["max_price"].excess(1650.0, 1600.0) == 50.0
    assert LIMITS["max_price"].excess(1500.0, 1600.0) == -100.0
    assert LIMITS["min_clearance"].excess(0.004, 0.01) == pytest.approx(0.006)
    assert LIMITS["min_clearance"].excess(0.02, 0.01) == pytest.approx(-0.01)


def test_the_default_task_keeps_its_fingerprint_and_objectives() -> None:
    task = load_task(ROOT / "examples" / "lighting.toml")
    assert task.objectives == DEFAULT_OBJECTIVES and task.limits == ()
    # Fields at their default are not hashed: studies made before [objectives] still resume.
    assert "objectives" not in run_fingerprint(task)["task"] and "limits" not in run_fingerprint(task)["task"]
    budget = load_task(ROOT / "examples" / "lighting_budget.toml")
    assert budget.objectives == ("position_error", "torque", "price", "mass")
    assert "objectives" in run_fingerprint(budget)["task"]
    # Limits in another order are the same problem.
    one = dict(budget.document, limits={"min_clearance": 0.001, "max_mass": 5.0})
    other = dict(budget.document, limits={"max_mass": 5.0, "min_clearance": 0.001})
    a, b = (cf_task_from_dict(d, relative_to=budget.path.parent) for d in (one, other))
    assert a.limits == b.limits == (("max_mass", 5.0), ("min_clearance", 0.001))
    assert run_fingerprint(a) == run_fingerprint(b)


LIGHTING = (ROOT / "examples" / "lighting.toml").read_text()
PRICED_LIGHTING = LIGHTING.replace('catalog = "actuator_module"', f'catalog = "{PRICED}"')


@pytest.mark.parametrize("case", [
    (('[base]', '[objectives]\nminimise = ["position_error", "speed"]\n[base]'),
     "minimise", "choose from position_error, torque, mass, price, joints"),
    (('[base]', '[objectives]\nminimise = ["position_error"]\n[base]'),
     "minimise", "at least two objectives"),
    (('[base]', '[objectives]\nminimise = ["torque", "mass"]\n[base]'),
     "objectives", "max_position_error"),
    (('[base]', '[objectives]\nminimise = ["position_error", "price"]\n[base]'),
     "objectives", "unpriced: module actuator_module, attachment attachment_1"),
    (('[base]', '[limits]\nmax_price = 100.0\n[base]'), "limits", "unpriced: module actuator_module"),
    (('[base]', '[limits]\nmax_weight = 1.0\n[base]'), "max_weight", "max_position_error"),
    (('[base]', '[limits]\nmax_mass = 0.0\n[base]'), "max_mass", "> 0"),
])
def test_bad_objectives_and_limits_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture, case: tuple) -> None:
    assert_bad_task_refused(tmp_path, capsys, LIGHTING, case)


def test_a_catalog_with_prices_but_no_currency_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    text = PRICED.read_text().replace('currency = "EUR"', "")
    path = tmp_path / "c.toml"
    path.write_text(text)
    assert main(["catalog", "check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "currency" in err and str(path) in err


def _solve(tmp_path: Path, text: str, trials: int = 40) -> Path:
    task = tmp_path / "t.toml"
    task.write_text(text)
    out = tmp_path / "run"
    assert main(["solve", str(task), "--trials", str(trials), "--out", str(out), "--no-recording", "--quiet"]) == 0
    return out


def test_a_price_limit_is_a_constraint_with_its_excess(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = _solve(tmp_path, PRICED_LIGHTING.replace("[base]", "[limits]\nmax_price = 1600.0\n[base]"))
    catalog = load_catalog(PRICED)
    grammar = Grammar(catalog)
    study = optuna.load_study(study_name="lighting", storage=optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(out / "study.journal"))))
    rows = {int(r["number"]): r for r in csv.DictReader((out / "trials.csv").open())}
    beyond = 0
    for t in study.get_trials(states=(optuna.trial.TrialState.COMPLETE,)):
        design = Design.from_json(t.user_attrs["design"])
        price = sum(n * {"module": catalog.module, "attachment": catalog.attachment,
                         "base_mount": catalog.base_mount}[k](i).price for (k, i), n in parts_of(grammar, design).items())
        assert t.constraints["max_price"] == pytest.approx(price - 1600.0)
        assert float(rows[t.number]["excess_max_price"]) == pytest.approx(price - 1600.0)
        beyond += price > 1600.0
        if price > 1600.0:
            assert rows[t.number]["feasible"] == "False"
    assert beyond > 0  # the limit binds on this catalog: the test can fail
    front = json.loads((out / "pareto.json").read_text())
    assert front["designs"] and all(d["price"] <= 1600.0 for d in front["designs"])
    assert front["currency"] == "EUR"
    assert front["objectives"] == ["position_error", "torque"] and front["limits"] == {"max_price": 1600.0}
    capsys.readouterr()
    assert main(["verify", str(out)]) == 0, capsys.readouterr().out
    # A resume replays the first trials (search/_reference.py) and goes on with the same limits.
    assert main(["solve", str(tmp_path / "t.toml"), "--trials", "3", "--out", str(out), "--no-recording", "--quiet"]) == 0
    assert len(list(csv.DictReader((out / "trials.csv").open()))) == 43


def test_position_error_bounded_not_minimised_and_a_clearance_limit(tmp_path: Path) -> None:
    text = LIGHTING.replace("[base]", '[objectives]\nminimise = ["torque", "mass"]\n'
                                      "[limits]\nmax_position_error = 0.12\nmin_clearance = 0.009\n[base]")
    out = _solve(tmp_path, text, trials=30)
    study = optuna.load_study(study_name="lighting", storage=optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(out / "study.journal"))))
    assert [d for d in study.metric_names] == ["E_tau [N m]", "mass [kg]"]
    rows = {int(r["number"]): r for r in csv.DictReader((out / "trials.csv").open())}
    checked = 0
    for t in study.get_trials(states=(optuna.trial.TrialState.COMPLETE,)):
        errors = [t.user_attrs[k]["error"] for k in t.user_attrs if k.startswith("target_")]
        if not errors:
            continue  # overlapping: no postures
        checked += 1
        assert t.constraints["max_position_error"] == pytest.approx(max(errors) - 0.12)
        clearance = float(rows[t.number]["clearance"])
        assert t.constraints["min_clearance"] == pytest.approx(0.009 - clearance)
        assert (rows[t.number]["feasible"] == "True") == (max(errors) <= 0.12 and clearance >= 0.009
                                                          and float(rows[t.number]["violation"]) <= 0.0)
    assert checked > 10
    designs = json.loads((out / "pareto.json").read_text())["designs"]
    assert designs, "no feasible design: the limits test nothing"
    assert all(max(x["error"] for x in d["targets"]) <= 0.12 and d["clearance"] >= 0.009 for d in designs)
    assert any(r["feasible"] == "False" and float(r["violation"]) <= 0.0 for r in rows.values())  # the limits bind


def test_four_objectives_verify_and_a_tampered_parts_list_or_mass_fails(tmp_path: Path,
                                                                      capsys: pytest.CaptureFixture) -> None:
    out = _solve(tmp_path, (ROOT / "examples" / "lighting_budget.toml").read_text().replace(
        'catalog = "actuator_module_example_prices"', f'catalog = "{PRICED}"'))
    front = json.loads((out / "pareto.json").read_text())
    designs = front["designs"]
    assert designs and all({"price", "mass", "parts"} <= set(d) for d in designs)
    points = np.array([(d["e_x"], d["e_tau"], d["price"], d["mass"]) for d in designs])
    assert len(non_dominated(points)) == len(points)  # every listed design is non-dominated in 4-d
    capsys.readouterr()
    assert main(["verify", str(out)]) == 0, capsys.readouterr().out
    assert main(["report", str(out)]) == 0
    summary = capsys.readouterr().out
    assert "price [EUR]" in summary and "mass [kg]" in summary and "also:         price " in summary
    from configurator import open_run
    from configurator.results._plot import pareto_figure

    run = open_run(out)
    fig = pareto_figure(run.task, run.trials(), front)
    assert len(fig.axes) == 6  # the 6 pairs of 4 objectives, one joint count
    assert fig.axes[5].get_xlabel().startswith("price") and fig.axes[5].get_ylabel().startswith("mass [kg]")
    # The recording's documents: the run's front table and each candidate list every objective.
    from configurator.recording._documents import candidate_summary, run_summary
    from configurator.results._recommend import final_front

    rows = run.trials()
    final = final_front(rows)
    table = run_summary(run.task, rows, final)
    assert "| E_x [m] | E_tau [N m] | price | mass [kg] |" in table
    first = final[0]
    text = candidate_summary(first, 1, len(final))
    assert f"- price = {first.value('price'):.4g}" in text and f"- mass = {first.value('mass'):.4g} kg" in text
    for change, said in ((lambda d: d.update(mass=d["mass"] + 0.01), "mass"),
                         (lambda d: d["parts"][0].update(count=2), "parts"),
                         (lambda d: d.update(price=d["price"] - 5.0), "price")):
        bad = Path(shutil.copytree(out, tmp_path / f"bad-{said}"))
        data = json.loads((bad / "pareto.json").read_text())
        change(data["designs"][0])
        (bad / "pareto.json").write_text(json.dumps(data))
        capsys.readouterr()
        assert main(["verify", str(bad)]) == 1
        assert said in capsys.readouterr().out


def test_joints_as_an_objective_gives_one_front_across_joint_counts(tmp_path: Path) -> None:
    text = LIGHTING.replace("joints = [3]", "joints = [2, 3]").replace(
        "[base]", '[objectives]\nminimise = ["position_error", "torque", "joints"]\n[base]')
    out = _solve(tmp_path, text)
    designs = json.loads((out / "pareto.json").read_text())["designs"]
    assert designs and all(d["overall"] for d in designs)
    rows = [r for r in csv.DictReader((out / "trials.csv").open()) if r["feasible"] == "True"]
    points = np.array([(float(r["e_x"]), float(r["e_tau"]), float(r["joints"])) for r in rows])
    assert len({r["joints"] for r in rows}) == 2
    # The brute-force front over both joint counts, as a set of points (a design drawn twice is one).
    expected = {tuple(points[i]) for i in _brute_front(points)}
    assert {(d["e_x"], d["e_tau"], float(d["joints"])) for d in designs} == expected


def test_catalog_check_price_range_equals_every_derivation_priced(capsys: pytest.CaptureFixture) -> None:
    import sys

    import configurator as cf
    from configurator.objectives._registry import parts_price

    price_range = sys.modules[cf.catalog_summary.__module__].price_range  # beside catalog_summary, wherever it lives

    grammar = Grammar(load_catalog(PRICED))
    for joints in (1, 2):
        prices = [parts_price(grammar.catalog, parts_of(grammar, Design(d, (0.0, 0.0, 0.0))))
                  for d in grammar.enumerate(joints)]
        assert price_range(grammar, joints) == (min(prices), max(prices))
    assert main(["catalog", "check", str(PRICED), "--joints", "2"]) == 0
    out = capsys.readouterr().out
    low, high = price_range(grammar, 2)
    assert "prices [EUR], cheapest .. dearest robot:" in out and f"2 joints: {low:.10g} .. {high:.10g}" in out


def test_a_partly_priced_catalog_is_refused_naming_the_unpriced_parts(tmp_path: Path,
                                                                       capsys: pytest.CaptureFixture) -> None:
    text = PRICED.read_text()
    for line in ("price = 35  # EXAMPLE price [EUR], invented\n", "price = 45  # EXAMPLE price [EUR], invented\n"):
        assert text.count(line) == 1
        text = text.replace(line, "")
    catalog = tmp_path / "partly.toml"
    catalog.write_text(text)
    assert main(["catalog", "check", str(catalog)]) == 0
    assert "2 parts unpriced, so price cannot be minimised or limited: attachment attachment_1, base mount side" \
        in capsys.readouterr().out
    task = LIGHTING.replace('catalog = "actuator_module"', f'catalog = "{catalog}"')
    assert_bad_task_refused(tmp_path, capsys, task, (("[base]", "[limits]\nmax_price = 1600.0\n[base]"), "limits",
                                                     "unpriced: attachment attachment_1, base mount side"))
