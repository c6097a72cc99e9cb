"""The task's [environment]: what it reads, and every kind of bad input as one stderr line, exit 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from configurator.task._task import load_task
from grammar import AT_BASE
from testkit import assert_bad_task_refused

GOOD = """
name = "t"
catalog = "actuator_module"
[base]
x = [-0.5, 0.0]
y = [-0.5, 0.5]
z = [0.0, 0.0]
[search]
joints = [3]
trials = 3
[[targets]]
position = [0.2, 0.0, 0.3]
[environment]
surface = true
[[environment.obstacles]]
name = "shelf"
size = [0.3, 0.6, 0.02]
position = [0.2, 0.0, 0.5]
rpy_deg = [0, 0, 90]
"""


def test_environment_values(tmp_path: Path) -> None:
    (tmp_path / "t.toml").write_text(GOOD)
    env = load_task(tmp_path / "t.toml").environment
    assert env.surface == AT_BASE
    (shelf,) = env.obstacles
    assert shelf.name == "shelf" and shelf.size.tolist() == [0.3, 0.6, 0.02]
    assert shelf.T_world_box[:3, 3].tolist() == [0.2, 0.0, 0.5]
    assert np.allclose(shelf.T_world_box[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]])
    (tmp_path / "u.toml").write_text(GOOD.replace("surface = true", "surface = -0.1"))
    assert load_task(tmp_path / "u.toml").environment.surface == -0.1
    (tmp_path / "v.toml").write_text(GOOD.replace("surface = true", "surface = false"))
    assert load_task(tmp_path / "v.toml").environment.surface is None
    (tmp_path / "w.toml").write_text(GOOD.split("[environment]")[0])
    assert load_task(tmp_path / "w.toml").environment.surface == AT_BASE  # on by default


BAD = {
    "non-positive size": (("size = [0.3, 0.6, 0.02]", "size = [0.3, 0.0, 0.02]"), "obstacles[shelf]: size", "must be > 0"),
    "negative size": (("size = [0.3, 0.6, 0.02]", "size = [-0.3, 0.6, 0.02]"), "obstacles[shelf]: size", "must be > 0"),
    "nan position": (("position = [0.2, 0.0, 0.5]", "position = [0.2, nan, 0.5]"), "obstacles[shelf]: position", "finite"),
    "nan surface": (("surface = true", "surface = nan"), "environment: surface", "finite"),
    "unknown obstacle key": (('name = "shelf"', 'name = "shelf"\ncolour = "red"'), "obstacles[shelf]: colour", "allowed keys are name, size, position, rpy_deg"),
    "unknown environment key": (("surface = true", "surface = true\nwalls = 4"), "environment: walls", "allowed keys are surface, obstacles"),
    "missing size": (("size = [0.3, 0.6, 0.02]\n", ""), "obstacles[shelf]: size", "is required"),
    "fixed surface above every target": (("surface = true", "surface = 0.4"), "environment: surface", "below some target"),
    "base surface above every target": (("z = [0.0, 0.0]", "z = [0.5, 0.6]"), "environment: surface", "above every target"),
}


@pytest.mark.parametrize("case", BAD, ids=list(BAD))
def test_bad_environment_is_one_line_exit_2_and_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture, case: str) -> None:
    assert_bad_task_refused(tmp_path, capsys, GOOD, BAD[case])
