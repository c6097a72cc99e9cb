"""Task files: every example loads; every kind of bad input is one stderr line and exit 2."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from configurator.cli._cli import main
from configurator._errors import TaskError
from configurator.task._task import load_task, task_from_dict
from grammar import catalog_from_dict, load_catalog
from grammar._toml import toml_text
from testkit import assert_bad_task_refused

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "examples").glob("*.toml"))

GOOD = """
name = "t"
catalog = "actuator_module"
[base]
x = [-1.0, 0.0]
y = [-1.0, 1.0]
z = [0.0, 0.0]
[search]
joints = [2, 3]
trials = 5
seed = 1
[payload]
mass = 0.5
[[targets]]
position = [0.2, 0.0, 0.3]
[[targets]]
position = [0.2, 0.1, 0.3]
axis = [0, 0, 2]
"""


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_examples_load(path: Path) -> None:
    task = load_task(path)
    assert task.targets and task.trials > 0 and task.catalog_path.is_file()


def test_good_task_values(tmp_path: Path) -> None:
    (tmp_path / "t.toml").write_text(GOOD)
    task = load_task(tmp_path / "t.toml")
    assert task.joints == (2, 3) and task.trials == 5 and task.seed == 1 and task.payload == 0.5
    assert task.base_ranges == ((-1.0, 0.0), (-1.0, 1.0), (0.0, 0.0))
    assert task.targets[1].axis == pytest.approx(np.array([0, 0, 1.0]))


BAD = {
    "malformed": (("[search]", "[search"), "t.toml", "malformed TOML"),
    "unknown key": (("seed = 1", "seed = 1\nspeed = 2"), "search: speed", "allowed keys are joints, trials, seed, within_rating"),
    "missing key": (("trials = 5\n", ""), "search: trials", "is required"),
    "inverted range": (("x = [-1.0, 0.0]", "x = [0.0, -1.0]"), "base: x", "low <= high must hold, got low=0, high=-1"),
    "nan": (("mass = 0.5", "mass = nan"), "payload: mass", "finite"),
    "no targets": (("[[targets]]\nposition = [0.2, 0.0, 0.3]\n[[targets]]\nposition = [0.2, 0.1, 0.3]\naxis = [0, 0, 2]\n", ""), "targets", "at least one"),
    "non-positive trials": (("trials = 5", "trials = 0"), "search: trials", "must be >= 1 and <= 100000, got 0"),
    "unknown catalog": (('catalog = "actuator_module"', 'catalog = "lego"'), "catalog", "must name a catalog"),
    "bad joints": (("joints = [2, 3]", "joints = [0]"), "search: joints", "must be >= 1 and <= 12, got 0"),
    "zero axis": (("axis = [0, 0, 2]", "axis = [0, 0, 0]"), "targets[1]: axis", "non-zero"),
    "unknown sampler": (("seed = 1", 'seed = 1\nsampler = "cmaes"'), "search: sampler", "must be one of tpe, tpe-plain, nsga2, random"),
    "budget past the limit": (("trials = 5", "trials = 1000000000000"), "search: trials", "must be >= 1 and <= 100000, got 1000000000000"),
    "seed past the samplers' range": (("seed = 1", "seed = 4294967296"), "search: seed", "must be >= 0 and <= 4294967295, got 4294967296"),
    "too many targets": (("[[targets]]\nposition = [0.2, 0.0, 0.3]\n", "[[targets]]\nposition = [0.2, 0.0, 0.3]\n" * 1001),
                         "targets", "at most 1000 [[targets]] entries"),
}


@pytest.mark.parametrize("case", BAD, ids=list(BAD))
def test_bad_task_is_one_line_exit_2_and_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture, case: str) -> None:
    assert_bad_task_refused(tmp_path, capsys, GOOD, BAD[case])


@pytest.mark.parametrize(
    "flags, rule",
    [(["--trials", "0"], "--trials: must be >= 1 and <= 100000"), (["--trials", "100001"], "--trials: must be >= 1 and <= 100000"),
     (["--seed", str(2**32)], "--seed: must be >= 0 and <= 4294967295"), (["--joints", "a,b"], "--joints"),
     (["--joints", str(2**70)], "--joints: must be >= 1 and <= 12"), (["--joints", "2,13"], "--joints: must be >= 1 and <= 12"), (["--workers", "0"], "--workers"),
     (["--sampler", "grid"], "--sampler: must be one of tpe, tpe-plain, nsga2, random")],
)
def test_bad_flags(tmp_path: Path, capsys: pytest.CaptureFixture, flags: list[str], rule: str) -> None:
    (tmp_path / "t.toml").write_text(GOOD)
    out = tmp_path / "run"
    assert main(["solve", str(tmp_path / "t.toml"), "--out", str(out), "--quiet", *flags]) == 2
    assert rule in capsys.readouterr().err
    assert not out.exists()


def test_bad_input_from_the_shell_has_no_traceback(tmp_path: Path) -> None:
    path = tmp_path / "t.toml"
    path.write_text(GOOD.replace("trials = 5", "trials = -3"))
    proc = subprocess.run([sys.executable, "-m", "configurator", "solve", str(path), "--out", str(tmp_path / "r")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "Traceback" not in proc.stderr
    assert "search: trials: must be >= 1 and <= 100000, got -3" in proc.stderr


# ------------------------------------------------------------------ a catalog in code

SHIPPED = ROOT / "catalogs" / "actuator_module.toml"


def _reordered(value):
    """The same tables with every key order reversed (TOML gives no meaning to it)."""
    if isinstance(value, dict):
        return {k: _reordered(value[k]) for k in reversed(list(value))}
    return [_reordered(v) for v in value] if isinstance(value, list) else value


def test_the_fingerprint_hashes_the_parsed_catalog(tmp_path: Path) -> None:
    from configurator.search._fingerprint import catalog_content, run_fingerprint

    tables = tomllib.loads(SHIPPED.read_text())
    # Written differently: keys reversed, another description and file name, the quarter turns
    # about z written as degrees (90 degrees is pi/2 to the last digit).
    other = _reordered(tables)
    other["catalog"]["description"] = "the same parts, described otherwise"
    for pose in other["placement_sets"]["four_ways"]:
        pose["rpy_deg"] = [0.0, 0.0, 90.0 * pose.pop("quarter_turns")[2]]
    (tmp_path / "other.toml").write_text(toml_text(other))
    assert catalog_content(tmp_path / "other.toml") == catalog_content(SHIPPED)
    task_data = tomllib.loads(GOOD)
    a = task_from_dict(task_data, catalog=load_catalog(SHIPPED))
    b = task_from_dict({**task_data, "catalog": str(tmp_path / "other.toml")})
    c = task_from_dict({**task_data, "catalog": other})
    assert run_fingerprint(a) == run_fingerprint(b) == run_fingerprint(c)
    # A number that changes the robots changes it.
    other["modules"][0]["mass"] = other["modules"][0]["mass"] + 0.01
    assert run_fingerprint(task_from_dict({**task_data, "catalog": other}))["catalog"] != run_fingerprint(a)["catalog"]


def test_a_task_carries_a_catalog_built_in_code(tmp_path: Path) -> None:
    import configurator as cf

    task_data = tomllib.loads(GOOD)
    del task_data["catalog"]
    tables = tomllib.loads(SHIPPED.read_text())
    tables["modules"][0]["joint"]["rated_torque"] = 11.0  # not the shipped catalog
    catalog = catalog_from_dict(tables, source="notebook catalog")
    task = task_from_dict({**task_data, "search": {"joints": [2], "trials": 3, "sampler": "random"}}, catalog=catalog)
    assert task.catalog is catalog and str(task.catalog_path) == "notebook catalog"
    run = cf.solve(task, out=tmp_path / "run", recording=False)
    assert len(run.trials()) == 3
    # The run folder keeps the catalog's tables: read back, the same catalog, and verify agrees.
    assert catalog_from_dict(tomllib.loads((tmp_path / "run" / "catalog.toml").read_text()),
                             source="notebook catalog", default_name=catalog.name) == catalog
    assert main(["verify", str(tmp_path / "run")]) == 0


def test_a_catalog_changed_after_it_was_built_is_refused() -> None:
    import dataclasses

    catalog = dataclasses.replace(load_catalog(SHIPPED), joint_overlap=0.01)
    with pytest.raises(TaskError, match="catalog: must be a Catalog made by grammar.catalog_from_dict"):
        task_from_dict(tomllib.loads(GOOD), catalog=catalog)
