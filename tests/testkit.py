"""Helpers shared by the tests: catalogs loaded once, random assemblies by seed."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from hypothesis import strategies as st

from grammar import Assembly, Grammar, derive, load_catalog, resolve_catalog_path


@lru_cache(maxsize=None)
def grammar_of(name: str) -> Grammar:
    """The grammar of a shipped catalog, loaded once per test session."""
    return Grammar(load_catalog(resolve_catalog_path(name)))


def assembly(catalog: str, seed: int, joints: int, base_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Assembly:
    """A uniformly random assembly of ``catalog`` with ``joints`` joints, fixed by ``seed``."""
    g = grammar_of(catalog)
    return derive(g, g.random(np.random.default_rng(seed), joints), base_xyz)


def design_strategies(min_payload: float, max_payload: float) -> dict[str, st.SearchStrategy]:
    """Hypothesis arguments for a random assembly: catalog, seed, joints, base [m], payload [kg]
    (0, or in [min_payload, max_payload])."""
    return dict(
        catalog=st.sampled_from(["actuator_module", "general"]),
        seed=st.integers(0, 2**32 - 1),
        joints=st.integers(1, 6),
        base=st.tuples(*[st.floats(-1.0, 1.0)] * 3),
        payload=st.one_of(st.just(0.0), st.floats(min_payload, max_payload)),
    )


def two_joint_task(name: str, trials: int, targets: tuple[tuple[float, float, float], ...] = ((0.15, 0.05, 0.30),)) -> str:
    """A small actuator-module task file's text: 2 joints, random sampler, seed 5, the base on a
    0.2 m line: cheap enough for the tests that kill, resume and share studies."""
    lines = [f'name = "{name}"', 'catalog = "actuator_module"', "[base]", "x = [-0.2, 0.0]", "y = [0.0, 0.0]",
             "z = [0.0, 0.0]", "[search]", "joints = [2]", f"trials = {trials}", "seed = 5", 'sampler = "random"']
    for p in targets:
        lines += ["[[targets]]", f"position = [{p[0]}, {p[1]}, {p[2]}]"]
    return "\n".join(lines) + "\n"


def assert_bad_task_refused(tmp_path, capsys, good: str, case: tuple) -> None:
    """The task file ``good`` with one text replaced, ``case = ((old, new), where, rule)``, is
    refused by ``configurator solve``: exit 2, one stderr line naming the file, the key
    (``where``) and what is allowed (``rule``), and no run folder written."""
    from configurator.cli._cli import main

    (old, new), where, rule = case
    assert old in good
    path = tmp_path / "t.toml"
    path.write_text(good.replace(old, new, 1))
    out = tmp_path / "run"
    assert main(["solve", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("configurator: ") and str(path) in err
    assert where in err and rule in err, err
    assert not out.exists()


def assert_bad_catalog_refused(tmp_path, capsys, good: str, case: tuple) -> None:
    """The catalog text ``good`` with one text replaced, ``case = ((old, new), where, rule)``, is
    refused alike by ``configurator catalog check`` and by ``configurator solve`` of a task that
    names it: exit 2, one stderr line naming the catalog file, the key (``where``) and what is
    allowed (``rule``), and no run folder written."""
    from configurator.cli._cli import main

    (old, new), where, rule = case
    assert old in good
    path = tmp_path / "c.toml"
    path.write_text(good.replace(old, new, 1))
    task = tmp_path / "t.toml"
    task.write_text(two_joint_task("t", 2).replace('catalog = "actuator_module"', f'catalog = "{path}"'))
    out = tmp_path / "run"
    for argv in (["catalog", "check", str(path)], ["solve", str(task), "--out", str(out), "--quiet"]):
        assert main(argv) == 2, argv
        captured = capsys.readouterr()
        err = captured.err
        assert err.count("\n") == 1 and err.startswith(f"configurator: {path}: "), err
        assert where in err and rule in err, err
        assert not captured.out and not out.exists()
