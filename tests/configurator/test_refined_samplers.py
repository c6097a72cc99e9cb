"""The baselines given the default's refinement: random and NSGA-II propose the discrete choices
and the torque weight, CasADi places the base, and the trial records the refined design."""

from __future__ import annotations

import json
from pathlib import Path

import optuna
import pytest

import configurator as cf
from configurator.evaluation._candidate import evaluate_design
from configurator.evaluation._design import Design
from configurator.search._search import REFINED, SAMPLERS, make_sampler
from configurator.search._space import base_start
from grammar import Grammar, load_catalog

LIGHTING = Path(__file__).resolve().parents[2] / "examples" / "lighting.toml"
#: NSGA-II's first generation is its population (50 by default): 70 trials reach the second.
TRIALS = 70


def _trials(sampler: str, seed: int, out: Path) -> list:
    run = cf.solve(cf.load_task(LIGHTING), trials=TRIALS, seed=seed, sampler=sampler, out=out, write=False)
    return run.study.get_trials(deepcopy=False)


@pytest.mark.parametrize("sampler", ["random-refine", "nsga2-refine"])
def test_a_refined_baseline_records_refined_designs(sampler: str, tmp_path: Path) -> None:
    task = cf.load_task(LIGHTING)
    grammar = Grammar(load_catalog(task.catalog_path))
    trials = _trials(sampler, 0, tmp_path / sampler)
    assert len(trials) == TRIALS
    start = list(base_start(task))
    moved = 0
    for t in trials:
        # The sampler proposes no base position, a torque weight in every trial.
        assert "torque_weight" in t.params and not {"base_x", "base_y", "base_z"} & set(t.params)
        proposed, weight = t.user_attrs["proposal"].split("|")
        assert json.loads(proposed)[1] == start and float(weight) == pytest.approx(t.params["torque_weight"], rel=1e-2)
        recorded = Design.from_json(t.user_attrs["design"])
        moved += list(recorded.base_xyz) != start
        if t.values is not None:  # the recorded numbers are the recorded (refined) design's
            again = evaluate_design(grammar, task, recorded)
            assert (again.e_x, again.e_tau) == pytest.approx(tuple(t.values), rel=1e-9, abs=1e-12)
    assert moved > TRIALS // 2, f"the refinement moved the base in {moved} of {TRIALS} trials"
    if sampler == "nsga2-refine":  # NSGA-II went past its random first generation
        assert max(t.system_attrs.get(optuna.samplers.NSGAIISampler._GENERATION_KEY, 0) for t in trials) >= 1


def test_the_plain_baseline_proposes_the_base_itself(tmp_path: Path) -> None:
    trials = _trials("random", 0, tmp_path / "plain")
    for t in trials:
        assert "torque_weight" not in t.params and "proposal" in t.user_attrs
        assert t.user_attrs["proposal"] == Design.from_json(t.user_attrs["design"]).key()


@pytest.mark.parametrize("sampler", ["random-refine", "nsga2-refine"])
def test_a_refined_baseline_repeats_with_its_seed(sampler: str, tmp_path: Path) -> None:
    def history(seed: int, folder: str) -> list:
        return [(t.params, t.user_attrs.get("design"), t.values) for t in _trials(sampler, seed, tmp_path / folder)]

    first = history(4, "a")
    assert history(4, "b") == first
    assert history(5, "c") != first


def test_every_sampler_a_task_names_is_made_and_the_refined_ones_are_among_them() -> None:
    assert REFINED <= set(SAMPLERS) and set(cf.SAMPLERS) <= set(SAMPLERS)
    task = cf.load_task(LIGHTING)
    for kind in cf.SAMPLERS:
        assert task.with_overrides(sampler=kind).sampler == kind
    for kind in SAMPLERS:
        assert make_sampler(kind, 0) is not None
    with pytest.raises(ValueError, match="random-refine"):
        make_sampler("random-refined", 0)
    with pytest.raises(cf.TaskError, match="nsga2-refine"):
        task.with_overrides(sampler="nsga2-refined")
