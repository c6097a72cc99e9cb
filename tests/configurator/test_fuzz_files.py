"""Fuzzing the task and catalog files (issue 19, item 8): the shipped examples and catalogs with
one value replaced (wrong types, huge, NaN, infinite or negative numbers, unicode), a key removed
or added, or the text cut or garbled. ``configurator solve`` (and ``catalog check``) must exit 0
or 2, never raise, and write nothing on exit 2.

Derandomized, a fixed number of examples, each with a deadline; ``--sampler random`` and one
trial keep each solve cheap.
"""

from __future__ import annotations

import contextlib
import io
import math
import signal
import tempfile
import tomllib
from datetime import timedelta
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from configurator.cli._cli import main
from grammar._toml import toml_text
from testkit import two_joint_task

ROOT = Path(__file__).resolve().parents[2]
FILES = [("task", p) for p in sorted((ROOT / "examples").glob("*.toml"))] + \
        [("catalog", p) for p in sorted((ROOT / "catalogs").glob("*.toml"))] * 2  # catalogs: as many as tasks
DOCUMENTS = {p: tomllib.loads(p.read_text()) for _, p in FILES}

#: Values that broke or nearly broke the reader before (issue 19's measured item 7) and their kin.
SPECIAL: list[Any] = [math.nan, math.inf, -math.inf, 1e308, -1e308, 1e300, 5e-324, -1.0, 0, 0.0, -0.0, 2**70, 2**1100,
                      2**63 - 1, -2**63, 99, 13, 1, "", "\x00", "a/b", "..", "a\nb", "é" * 300, "🤖", "c" * 5000, [], {},
                      [1e308, 1e308, 0], [0, 0, 0], [math.nan] * 3, [[1, 0], [0, 1]], True, False]
VALUES = st.one_of(
    st.sampled_from(SPECIAL),
    st.sampled_from(SPECIAL),
    st.sampled_from(SPECIAL),  # thrice: the values most likely to break something
    st.text(max_size=12),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.lists(st.one_of(st.floats(), st.integers(-5, 5), st.text(max_size=3)), max_size=4),
    st.booleans(),
    st.dictionaries(st.text(max_size=6), st.integers(-3, 3), max_size=2),
)


def _paths(value: Any, prefix: tuple = ()) -> list[tuple]:
    """Every place in a document: the keys and indices that lead to it."""
    out = [prefix]
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for k, v in items:
        out += _paths(v, prefix + (k,))
    return out


PATHS = {p: _paths(d)[1:] for p, d in DOCUMENTS.items()}


def _mutated(document: Any, path: tuple, how: str, value: Any) -> Any:
    """A copy of ``document`` with the thing at ``path`` replaced, removed, or given an extra key."""
    if not path:
        return value
    head, rest = path[0], path[1:]
    if isinstance(document, dict):
        copy = dict(document)
    else:
        copy = list(document)
    if rest:
        copy[head] = _mutated(copy[head], rest, how, value)
    elif how == "delete":
        del copy[head]
    elif how == "add" and isinstance(copy[head], dict):
        copy[head] = {**copy[head], "unexpected_key": value}
    else:
        copy[head] = value
    return copy


def _leaves(paths: list[tuple], document: Any) -> list[tuple]:
    """The places holding a number, a string or a boolean (where most rules are)."""
    def at(path: tuple) -> Any:
        value = document
        for k in path:
            value = value[k]
        return value
    return [p for p in paths if not isinstance(at(p), (dict, list))]


def _by_key(paths: list[tuple]) -> dict[str, list[tuple]]:
    """Places grouped by the key naming them (the last string in the path), so that each kind of
    value (``mass``, ``joints``, ``name``, ...) is as likely to be changed as the 27 target coordinates."""
    groups: dict[str, list[tuple]] = {}
    for path in paths:
        groups.setdefault(next((k for k in reversed(path) if isinstance(k, str)), ""), []).append(path)
    return groups


LEAVES = {p: _by_key(_leaves(PATHS[p], d)) for p, d in DOCUMENTS.items()}
PLACES = {p: _by_key(PATHS[p]) for p in DOCUMENTS}


@st.composite
def file_texts(draw: st.DrawFn) -> tuple[str, Path, str]:
    """(kind, shipped file, mutated text): one to three values changed, or the text cut or garbled."""
    kind, path = draw(st.sampled_from(FILES))
    how = draw(st.sampled_from(["leaf", "leaf", "leaf", "replace", "delete", "add", "cut", "garble"]))
    if how in ("cut", "garble"):
        text = path.read_text()
        at = draw(st.integers(0, len(text)))
        return kind, path, text[:at] if how == "cut" else text[:at] + draw(st.text(min_size=1, max_size=3)) + text[at:]
    document = DOCUMENTS[path]
    for _ in range(draw(st.integers(1, 3))):
        groups = LEAVES[path] if how == "leaf" else PLACES[path]
        where = draw(st.sampled_from(groups[draw(st.sampled_from(sorted(groups)))]))
        try:
            document = _mutated(document, where, "replace" if how == "leaf" else how, draw(VALUES))
        except (KeyError, IndexError, TypeError):  # an earlier change removed or replaced that place
            pass
    return kind, path, toml_text(document)


#: Seconds after which one command counts as hung (a solve of one trial takes about 1 s; the first
#: of a joint count compiles its kinematics, seconds more). Not a speed test: only a hang reaches it.
HANG = 120


class Hung(Exception):
    pass


def _hung(signum: int, frame: Any) -> None:
    raise Hung(f"no exit within {HANG} s")


def _run(argv: list[str]) -> tuple[int, str]:
    """Exit status and stderr of ``configurator argv`` in this process; a hang raises :class:`Hung`."""
    err = io.StringIO()
    previous = signal.signal(signal.SIGALRM, _hung)
    signal.alarm(HANG)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(argv)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    return code, err.getvalue()


LIGHTING = ROOT / "examples" / "lighting.toml"
ACTUATOR = ROOT / "catalogs" / "actuator_module.toml"


def _edit(path: Path, old: str, new: str) -> str:
    text = path.read_text()
    assert old in text
    return text.replace(old, new, 1)


@example(("task", LIGHTING, _edit(LIGHTING, "joints = [3]", f"joints = [{2**70}]")))  # hung
@example(("task", LIGHTING, _edit(LIGHTING, 'name = "lighting"', 'name = "a\\u0000b"')))  # ValueError
@example(("task", LIGHTING, _edit(LIGHTING, "mass = 0.3", "mass = 1e300")))  # OverflowError
@example(("task", LIGHTING, _edit(LIGHTING, 'catalog = "actuator_module"', f'catalog = "{"c" * 5000}"')))  # OSError
@example(("task", LIGHTING, _edit(LIGHTING, 'name = "lighting"', 'name = "lighting"\nx = ' + "[" * 5000 + "]" * 5000)))
@example(("catalog", ACTUATOR, _edit(ACTUATOR, "mass = 0.45", "mass = 1e308")))  # every trial failed
@settings(derandomize=True, database=None, max_examples=80, deadline=timedelta(seconds=30),
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(file_texts())
def test_a_mutated_file_is_exit_0_or_one_line_and_exit_2(case: tuple[str, Path, str]) -> None:
    kind, shipped, text = case
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        path = folder / ("c.toml" if kind == "catalog" else "t.toml")
        path.write_text(text)
        runs = []
        if kind == "catalog":
            (folder / "t.toml").write_text(two_joint_task("fuzz", 1).replace('"actuator_module"', f'"{path}"'))
            code, err = _run(["catalog", "check", str(path), "--joints", "3"])
            assert code in (0, 2), (code, err)
            runs.append((code, err))
        out = folder / "run"
        code, err = _run(["solve", str(folder / "t.toml"), "--trials", "1", "--out", str(out), "--quiet",
                          "--no-recording", "--sampler", "random"])
        runs.append((code, err))
        for code, err in runs:
            assert code in (0, 2), (code, err)
            if code == 2:
                assert err.count("\n") == 1 and err.startswith("configurator: "), err
        if code == 2:
            assert not out.exists(), err
            assert sorted(p.name for p in folder.iterdir()) == sorted({path.name, "t.toml"})
        else:
            assert (out / "pareto.json").is_file()
