"""The public API: the documented example runs as written, calls leave global state alone, the
wheel carries the catalogs, and the benchmarks use public names only."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _python_blocks(markdown: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", markdown.read_text(), flags=re.S)


def test_the_documented_example_runs_as_written(tmp_path: Path) -> None:
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    blocks = _python_blocks(ROOT / "docs" / "api.md")
    assert len(blocks) == 2
    printed = []
    for k, block in enumerate(blocks):
        script = tmp_path / f"block{k}.py"
        script.write_text(block)
        proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True,
                              timeout=600, env=_env_with_repo())
        assert proc.returncode == 0, proc.stderr
        printed.append(proc.stdout.splitlines())
    run = tmp_path / "runs" / "api-example"
    front = json.loads((run / "pareto.json").read_text())
    assert front["trials"] == 20 and front["designs"]
    for d in front["designs"]:
        assert (run / d["urdf"]).is_file() and (run / d["instructions"]).is_file()
    assert (run / "candidates.rrd").is_file()
    # The first block printed one line per front design with its URDF path, then a heading.
    assert sum(line.endswith(".urdf") for line in printed[0]) == len(front["designs"])
    assert printed[0][-1].startswith("#")


def _env_with_repo() -> dict[str, str]:
    import os

    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test_a_notebook_keeps_its_logging_level_and_plot_backend(tmp_path: Path) -> None:
    code = textwrap.dedent(f"""
        import sys
        import matplotlib
        matplotlib.use("svg")  # what a notebook chose
        import optuna
        optuna.logging.set_verbosity(optuna.logging.INFO)
        import configurator as cf
        heavy = [m for m in ("casadi", "rerun", "networkx", "xacro") if m in sys.modules]
        assert not heavy, heavy
        task = cf.load_task({str(ROOT / "examples" / "lighting.toml")!r})
        run = cf.solve(task, trials=4, out={str(tmp_path / "run")!r}, recording=False)
        assert optuna.logging.get_verbosity() == optuna.logging.INFO, optuna.logging.get_verbosity()
        assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
        assert (run.path / "pareto.png").is_file()
        print("ok")
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                          env=_env_with_repo())
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


def test_a_task_built_in_code_is_validated_like_a_file(tmp_path: Path) -> None:
    import configurator as cf

    data = {"name": "in-code", "catalog": "actuator_module", "base": {"x": [0.0, 0.0], "y": [0.0, 0.0], "z": [0.0, 0.0]},
            "search": {"joints": [2], "trials": 3}, "targets": [{"position": [0.1, 0.0, 0.2]}]}
    task = cf.Task.from_dict(data)
    assert task.joints == (2,) and task.catalog_path.name == "actuator_module.toml"
    with pytest.raises(cf.TaskError, match=r"search: trials: .*>= 1"):
        cf.task_from_dict({**data, "search": {"joints": [2], "trials": 0}}, source="notebook")
    run = cf.solve(task, out=tmp_path / "run", recording=False)
    assert len(run.trials()) == 3
    assert {d.trial for d in run.front()} <= {t.number for t in run.trials() if t.feasible}
    assert all(d.clearance >= -1e-9 and d.clearance == d.result.clearance for d in run.front())


def test_benchmarks_use_only_public_names() -> None:
    private = re.compile(r"^\s*(from|import)\s+(configurator|grammar)(\.\w+)*\._\w+|"
                         r"^\s*from\s+(configurator|grammar)(\.\w+)*\s+import\s+.*\b_\w+", re.M)
    offenders = {p.name: m.group(0).strip() for p in (ROOT / "benchmarks").glob("*.py")
                 for m in [private.search(p.read_text())] if m}
    assert not offenders, offenders


def test_the_file_locks_import_without_fcntl() -> None:
    # Windows has no fcntl: the compile cache, the journal and the output sets must still import
    # (configurator._lock falls back to msvcrt there).
    code = ("import sys; sys.modules['fcntl'] = None; import configurator.kinematics._compile, "
            "configurator.search._storage, configurator.results._swap; print('ok')")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env_with_repo())
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


def test_an_installed_wheel_solves_from_another_folder(tmp_path: Path) -> None:
    """`pip install .` (not editable) into a fresh environment carries the catalogs."""
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(ROOT)],
                   check=True, capture_output=True, timeout=600)
    (wheel,) = wheels.glob("configurator-*.whl")
    env_dir = tmp_path / "env"
    subprocess.run([sys.executable, "-m", "venv", str(env_dir)], check=True, capture_output=True)
    py = env_dir / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)], check=True,
                   capture_output=True, timeout=600)
    # Its dependencies come from the test environment: a path entry after the new site-packages
    # (a .pth-added folder's own .pth files, such as the editable install's finder, are not run).
    site = next((env_dir / "lib").glob("python3*/site-packages"))
    deps = next(p for p in map(Path, sys.path) if p.name == "site-packages" and (p / "optuna").is_dir())
    (site / "test-deps.pth").write_text(str(deps) + "\n")
    work = tmp_path / "elsewhere"
    work.mkdir()
    (work / "task.toml").write_text(textwrap.dedent("""
        name = "wheel"
        catalog = "actuator_module"
        [base]
        x = [0.0, 0.0]
        y = [0.0, 0.0]
        z = [0.0, 0.0]
        [search]
        joints = [2]
        trials = 5
        [[targets]]
        position = [0.1, 0.0, 0.15]
    """))
    where = subprocess.run([str(py), "-c", "import configurator, grammar; print(configurator.__file__, grammar.CATALOG_DIR)"],
                           cwd=work, capture_output=True, text=True, check=True).stdout
    assert str(ROOT) not in where and str(env_dir) in where, where
    proc = subprocess.run([str(env_dir / "bin" / "configurator"), "solve", "task.toml", "--quiet"], cwd=work,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    front = json.loads((work / "runs" / "wheel" / "pareto.json").read_text())
    assert front["trials"] == 5
    # Every subpackage of the source tree is in the wheel.
    import zipfile

    names = zipfile.ZipFile(wheel).namelist()
    for init in list((ROOT / "configurator").rglob("__init__.py")) + list((ROOT / "grammar").rglob("__init__.py")):
        assert str(init.relative_to(ROOT)) in names, init


def test_view_imports_only_what_viewing_needs(tmp_path: Path) -> None:
    code = ("import sys\nfrom configurator.cli._cli import main\n"
            f"status = main(['view', {str(tmp_path / 'absent')!r}])\n"
            "heavy = sorted({m.split('.')[0] for m in sys.modules} & {'optuna', 'networkx', 'xacro', 'casadi', 'grammar', 'numpy'})\n"
            "print(status, heavy)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env_with_repo())
    assert proc.stdout.strip() == "2 []", (proc.stdout, proc.stderr)
    assert proc.stderr.count("\n") == 1 and "no such run folder" in proc.stderr


def test_subpackages_import_in_pipeline_order_without_cycles() -> None:
    """No module imports a module of a later pipeline stage (so there can be no cycle)."""
    order = ["task", "kinematics", "evaluation", "search", "results", "recording", "cli"]
    late = re.compile(r"^\s*from \.\.(\w+)\.", re.M)
    for stage, name in enumerate(order):
        for module in (ROOT / "configurator" / name).glob("*.py"):
            for imported in late.findall(module.read_text()):
                if imported in order:
                    assert order.index(imported) <= stage, f"{module.relative_to(ROOT)} imports configurator.{imported}"
