"""Limits on every number and string of task and catalog files (issue 19, measured item 7): each
case is one stderr line naming the file, the key and what is allowed, exit 2, nothing written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from configurator.task._task import load_task
from grammar import MAX_CONNECTIONS, load_catalog
from testkit import assert_bad_catalog_refused, assert_bad_task_refused

ROOT = Path(__file__).resolve().parents[2]
CATALOG = (ROOT / "catalogs" / "actuator_module.toml").read_text()

TASK = """
name = "t"
catalog = "actuator_module"
[base]
x = [-0.2, 0.0]
y = [0.0, 0.0]
z = [0.0, 0.0]
[search]
joints = [2]
trials = 2
sampler = "random"
[payload]
mass = 0.5
[environment]
surface = true
[[environment.obstacles]]
name = "box"
size = [0.1, 0.1, 0.1]
position = [-0.5, 0.0, 0.5]
[[targets]]
position = [0.2, 0.0, 0.3]
[[targets]]
position = [0.2, 0.1, 0.3]
axis = [0, 0, 2]
"""

TASK_CASES = {
    # measured item 7, one by one
    "catalog path of 5000 characters": (('catalog = "actuator_module"', 'catalog = "' + "c" * 5000 + '"'),
                                        ": catalog:", "must be a file path of 1 to 1024 characters"),
    "name of 300 characters": (('name = "t"', 'name = "' + "n" * 300 + '"'), ": name:", "must be a name of 1 to 100 characters"),
    "NUL in the name": (('name = "t"', 'name = "a\\u0000b"'), ": name:", "without '/' or '@' (nor '\\' or control characters)"),
    "2**70 joints": (("joints = [2]", f"joints = [{2**70}]"), "search: joints", "must be >= 1 and <= 12"),
    "99 joints": (("joints = [2]", "joints = [99]"), "search: joints", "must be >= 1 and <= 12"),
    "payload of 1e300 kg": (("mass = 0.5", "mass = 1e300"), "payload: mass", "must be >= 0 and <= 10000"),
    "target 1e300 m away": (("position = [0.2, 0.0, 0.3]", "position = [1e300, 0.0, 0.3]"), "targets[0]: position",
                            "must be >= -100 and <= 100"),
    # the same kinds, elsewhere
    "name with a newline": (('name = "t"', 'name = "a\\nb"'), ": name:", "control characters"),
    "name with a backslash": (('name = "t"', 'name = "a\\\\b"'), ": name:", "'\\'"),
    "name not a string": (('name = "t"', "name = 3"), ": name:", "got int 3"),
    "trials of 2**70": (("trials = 2", f"trials = {2**70}"), "search: trials", "must be >= 1 and <= 100000"),
    "an int beyond floats": (("mass = 0.5", f"mass = {2**1100}"), "payload: mass", "must be finite"),
    "base box 1e300 m wide": (("x = [-0.2, 0.0]", "x = [-1e300, 0.0]"), "base: x", "must be >= -100 and <= 100"),
    "obstacle 1e308 m large": (("size = [0.1, 0.1, 0.1]", "size = [1e308, 0.1, 0.1]"), "environment.obstacles[box]: size",
                               "must be >= -100 and <= 100"),
    "obstacle turned 1e308 degrees": (("position = [-0.5, 0.0, 0.5]", "position = [-0.5, 0.0, 0.5]\nrpy_deg = [1e308, 0, 0]"),
                                      "environment.obstacles[box]: rpy_deg", "must be >= -360 and <= 360"),
    "surface 1e308 m low": (("surface = true", "surface = -1e308"), "environment: surface", "must be >= -100 and <= 100"),
    "obstacle name with NUL": (('name = "box"', 'name = "b\\u0000x"'), "environment.obstacles", "control characters"),
    "description not text": (('name = "t"', 'name = "t"\ndescription = [1]'), ": description:", "must be a string"),
    "joints a huge list": (("joints = [2]", "joints = [" + ", ".join(["2"] * 13) + "]"), "search: joints",
                           "must be a list of 1 to 12 joint counts"),
}


@pytest.mark.parametrize("case", TASK_CASES, ids=list(TASK_CASES))
def test_a_task_value_past_its_limit_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture, case: str) -> None:
    assert_bad_task_refused(tmp_path, capsys, TASK, TASK_CASES[case])


CATALOG_CASES = {
    # measured item 7
    "module mass of 1e308 kg": (("mass = 0.45", "mass = 1e308"), "modules[actuator_module]: mass", "must be > 0 and <= 10000"),
    "box of 1e308 m": (("size = [0.07, 0.07, 0.115]", "size = [1e308, 0.07, 0.115]"), "modules[actuator_module].boxes[0]: size",
                       "must be >= -100 and <= 100"),
    # the same kinds, elsewhere
    "rated torque of 1e308 N m": (("rated_torque = 22.0", "rated_torque = 1e308"), "modules[actuator_module].joint: rated_torque",
                                  "must be > 0 and <= 1e+06"),
    "joint limit of -1e308 degrees": (("lower_deg = -90", "lower_deg = -1e308"), "modules[actuator_module].joint: lower_deg",
                                      "must be >= -360 and <= 360"),
    "centre of mass 1e308 m away": (("com = [0, 0, 0.05]", "com = [0, 0, 1e308]"), "modules[actuator_module]: com",
                                    "must be >= -100 and <= 100"),
    "joint overlap of 1e308 m": (("joint_overlap = 0.0", "joint_overlap = 1e308"), "catalog: joint_overlap", "<= 100"),
    "zero joint axis": (("axis = [0, 1, 0]", "axis = [0, 0, 0]"), "modules[actuator_module].joint: axis", "non-zero direction"),
    "ten quarter turns": (("quarter_turns = [0, 0, 3] },\n]", "quarter_turns = [0, 0, 10] },\n]"), "placement_sets.four_ways[3]: "
                          "quarter_turns", "must be >= -4 and <= 4"),
    "module id with NUL": (('id = "actuator_module"', 'id = "a\\u0000m"'), "id", "control characters"),
    "module id of 300 characters": (('id = "actuator_module"', 'id = "' + "m" * 300 + '"'), "id", "1 to 100 characters"),
    "description not text": (("description = \"The paper's", "description = 5 # "), "catalog: description",
                             "must be a string of at most 10000 characters"),
}


@pytest.mark.parametrize("case", CATALOG_CASES, ids=list(CATALOG_CASES))
def test_a_catalog_value_past_its_limit_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture, case: str) -> None:
    assert_bad_catalog_refused(tmp_path, capsys, CATALOG, CATALOG_CASES[case])


def _many_connections(n_mounts: int, n_placements: int) -> str:
    """The shipped catalog plus one [[connections]] entry on ``n_mounts`` mounts with ``n_placements``."""
    placements = ", ".join(f'{{ name = "p{k}", rpy_deg = [0, 0, {k % 360}] }}' for k in range(n_placements))
    mounts = ", ".join(f'"m{k}"' for k in range(n_mounts))
    extra = "".join(f"m{k} = {{ xyz = [0, 0, 0.06] }}\n" for k in range(n_mounts))
    text = CATALOG.replace("\n[modules.mounts]\n", "\n[modules.mounts]\n" + extra, 1)
    return text + f'\n[[connections]]\nid = "many"\nattachment = "attachment_1"\nmounts = [{mounts}]\nnext = [{placements}]\n'


def test_a_catalog_of_100000_connections_is_refused_before_they_are_built(tmp_path: Path, capsys) -> None:
    # 100 mounts x 1000 placements: one entry, 100,000 connections (the took 37 s to check).
    text = _many_connections(100, 1000)
    case = ((text[:20], text[:20]), "connections", f"at most {MAX_CONNECTIONS} connections (one per mount and placement")
    assert_bad_catalog_refused(tmp_path, capsys, text, case)


def test_a_catalog_file_too_large_is_refused(tmp_path: Path, capsys) -> None:
    # 100,000 [[connections]] entries are megabytes of TOML: refused before parsing.
    entry = '\n[[connections]]\nid = "c{}"\nattachment = "attachment_1"\nmounts = ["shaft_a"]\nnext = "four_ways"\n'
    text = CATALOG + "".join(entry.format(k) for k in range(100_000))
    case = ((text[:20], text[:20]), "", "is larger than 2000000 bytes")
    assert_bad_catalog_refused(tmp_path, capsys, text, case)


def test_a_target_5_m_away_and_huge_axes_are_accepted(tmp_path: Path) -> None:
    # Far targets are a task's business (the arm will not reach: a large E_x); an axis written
    # with huge or tiny entries is a direction like any other (its norm scaled, not overflowed).
    text = (TASK.replace("position = [0.2, 0.0, 0.3]", "position = [5.0, 0.0, 0.3]")
            .replace("axis = [0, 0, 2]", "axis = [1e308, 1e308, 0]"))
    (tmp_path / "t.toml").write_text(text)
    task = load_task(tmp_path / "t.toml")
    assert task.targets[0].position.tolist() == [5.0, 0.0, 0.3]
    assert task.targets[1].axis == pytest.approx([np.sqrt(0.5), np.sqrt(0.5), 0.0], abs=1e-15)
    (tmp_path / "t.toml").write_text(text.replace("axis = [1e308, 1e308, 0]", "axis = [0, 3e-310, 4e-310]"))
    assert load_task(tmp_path / "t.toml").targets[1].axis == pytest.approx([0.0, 0.6, 0.8], abs=1e-15)
    catalog = tmp_path / "c.toml"
    catalog.write_text(CATALOG.replace("axis = [0, 1, 0]", "axis = [0, 1e308, 1e308]"))
    (module,) = load_catalog(catalog).modules
    assert module.joint.axis == pytest.approx((0.0, np.sqrt(0.5), np.sqrt(0.5)), abs=1e-15)


@pytest.mark.parametrize("joints", ["0", "13", str(2**70)])
def test_catalog_check_counts_at_most_the_joints_a_task_may_ask_for(capsys, joints: str) -> None:
    from configurator.cli._cli import main

    assert main(["catalog", "check", str(ROOT / "catalogs" / "general.toml"), "--joints", joints]) == 2
    captured = capsys.readouterr()
    assert not captured.out and captured.err.count("\n") == 1
    assert "catalog check --joints): must be >= 1 and <= 12, got " + joints in captured.err, captured.err
