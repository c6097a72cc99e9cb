"""The first run of a new user: the summary leads with the recommended design (the viewer's
opening design), warnings name targets nothing can reach, the counts agree, pareto.png is
readable, the command line lists its samplers and version, and the instructions give each
target's posture."""

from __future__ import annotations

import contextlib
import io
import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from configurator.cli._cli import main
from configurator.evaluation._evaluate import REACHED

from rrdkit import read_rows
from testkit import grammar_of, two_joint_task

ROOT = Path(__file__).resolve().parents[2]


def _lighting(tmp_path: Path, trials: int, replace: dict[str, str] | None = None) -> Path:
    text = (ROOT / "examples" / "lighting.toml").read_text().replace("trials = 1000", f"trials = {trials}")
    for old, new in (replace or {}).items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "lighting.toml"
    path.write_text(text)
    return path


def _rule_by_hand(designs: list[dict]) -> int:
    """The recommendation from pareto.json alone: of the overall front, the least E_tau that
    reaches every target within 1 mm (each target's own error), else the least E_x."""
    overall = [d for d in designs if d["overall"]]
    every = [d for d in overall if all(t["error"] < 1e-3 for t in d["targets"])]
    if every:
        return min(every, key=lambda d: (d["e_tau"], d["e_x"], d["trial"]))["trial"]
    return min(overall, key=lambda d: (d["e_x"], d["e_tau"], d["trial"]))["trial"]


@pytest.fixture(scope="module")
def lighting_run(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """``configurator solve lighting.toml --trials 80`` run from the task's folder, as the README says."""
    folder = tmp_path_factory.mktemp("first")
    task = _lighting(folder, 80)
    mp = pytest.MonkeyPatch()
    mp.chdir(folder)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["solve", task.name])
    mp.undo()
    run = folder / "runs" / "lighting"
    return {"folder": folder, "code": code, "out": out.getvalue(), "err": err.getvalue(), "run": run,
            "front": json.loads((run / "pareto.json").read_text())}


def test_the_summary_leads_with_the_recommended_design_the_viewer_opens_on(lighting_run: dict) -> None:
    import configurator as cf
    from configurator.recording._scene import PARETO_TIMELINE

    assert lighting_run["code"] == 0
    front, out, run = lighting_run["front"], lighting_run["out"], lighting_run["run"]
    lines = out.splitlines()
    trial = _rule_by_hand(front["designs"])
    # pareto.json, the API and the summary's first design all name the rule's design ...
    assert front["recommended"]["trial"] == trial and front["recommended"]["reason"]
    assert cf.open_run(run).recommended().trial == trial
    assert lines[0].startswith("80 trials in runs/lighting: ")
    # The first design the summary names (after the header and a count of failed candidates).
    said = [x for x in lines[1:] if x.strip() and " candidates failed, e.g. trial " not in x]
    assert said[0].startswith(f"Recommended: trial {trial}, "), out
    # ... which is the design the recording comes to rest on (the last step of ``pareto``).
    rows = read_rows(run / "candidates.rrd", PARETO_TIMELINE)
    last = max(t for t in rows["instructions"] if t is not None)
    text = rows["instructions"][last][0]["TextDocument:text"][0]
    assert text.startswith("**The opening design**") and f"## Trial {trial}\n" in text
    # k of n targets within 1 mm, and the worst target, from the per-target errors.
    design = next(d for d in front["designs"] if d["trial"] == trial)
    errors = [t["error"] for t in design["targets"]]
    k = sum(e < 1e-3 for e in errors)
    assert f"({k} of {len(errors)} targets within 1 mm; the worst, target {int(np.argmax(errors)) + 1}, " in said[0]
    # Paths the user can open from where they stand (the task's folder).
    for label, suffix in (("URDF", ".urdf"), ("instructions", ".md")):
        line = next(x for x in lines if x.strip().startswith(f"{label}:"))
        path = line.split(":", 1)[1].strip()
        assert path == f"runs/lighting/designs/trial-{trial}{suffix}" and (lighting_run["folder"] / path).is_file()
    assert "  recording:    runs/lighting/candidates.rrd" in out
    # At most 10 front lines, the rest counted, then the next commands; no unexplained '*'.
    table = [x for x in lines if re.match(r"^\s+\d+\s+\d+\s+", x)]
    assert len(table) == min(10, len(front["designs"]))
    if len(front["designs"]) > 10:
        assert f"  ... {len(front['designs']) - 10} more in runs/lighting/pareto.json" in lines
    for command in ("view", "verify", "report"):
        assert f"  configurator {command} runs/lighting " in out
    assert not any(x.lstrip().startswith("*") for x in lines)


def test_no_warning_when_every_target_is_reached(lighting_run: dict) -> None:
    reached_all = all(any(d["targets"][k]["error"] < REACHED for d in lighting_run["front"]["designs"])
                      for k in range(9))
    assert ("warning" in lighting_run["err"]) == (not reached_all), lighting_run["err"]


def test_far_and_below_surface_targets_are_warned_even_quiet(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    task = _lighting(tmp_path, 5, {"position = [0.20, -0.12, 0.40]": "position = [5.0, -0.12, 0.40]",
                                   "position = [0.20, 0.00, 0.40]": "position = [0.20, 0.00, -1.50]"})
    assert main(["solve", str(task), "--out", str(tmp_path / "run"), "--quiet", "--no-recording"]) == 0
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert all(line.startswith("configurator: warning: ") for line in lines), lines
    far = [x for x in lines if x.startswith("configurator: warning: target 1 at (5, -0.12, 0.4) m is ")]
    assert len(far) == 1 and "farther than any robot of the catalog with 3 joints reaches" in far[0]
    below = [x for x in lines if "target 2 at (0.2, 0, -1.5) m lies below the mounting surface" in x]
    assert len(below) == 1
    # After the run: both are unreached, each with its least error over the front.
    front = json.loads((tmp_path / "run" / "pareto.json").read_text())["designs"]
    for k in (1, 2):
        least = min(d["targets"][k - 1]["error"] for d in front)
        line = next(x for x in lines if re.match(rf"configurator: warning: target {k} at .*: no design on the front", x))
        assert f"the least error is {least:.3g} m" in line


def test_the_reach_bound_holds_for_every_sampled_robot_and_posture() -> None:
    """Brute force: random robots of both catalogs at random postures within their limits never
    put the end effector farther from the base than the bound; the bound is not loose by more
    than the chain's own bends (a straight-ish chain comes within 35 % of it)."""
    from grammar import derive
    from grammar._reach import reach_bound

    rng = np.random.default_rng(3)
    for name in ("actuator_module", "general"):
        g = grammar_of(name)
        for n in (1, 2, 3):
            bound = reach_bound(g, [n])
            farthest = 0.0
            for _ in range(150):
                chain = derive(g, g.random(rng, n)).chain()
                for q in rng.uniform(chain.lower, chain.upper, size=(20, n)):
                    farthest = max(farthest, float(np.linalg.norm(chain.T_world_ee(q)[:3, 3])))
            assert farthest <= bound + 1e-9, (name, n, farthest, bound)
            assert farthest >= 0.65 * bound, (name, n, farthest, bound)
    assert reach_bound(grammar_of("general"), [1, 3]) == reach_bound(grammar_of("general"), [3])


def test_the_surface_rule_of_the_warning_is_the_collision_check_rule() -> None:
    """The lowest surface the warning uses is the base mount's underside at the lowest base z,
    as ``Environment.surface_height`` puts it for every robot of the catalog."""
    import configurator as cf
    from configurator.results._warnings import lowest_surface
    from grammar import derive

    task = cf.load_task(ROOT / "examples" / "lighting.toml")
    g = grammar_of("actuator_module")
    rng = np.random.default_rng(0)
    low = tuple(lo for lo, _ in task.base_ranges)
    heights = [task.environment.surface_height(derive(g, g.random(rng, 3), low).chain()) for _ in range(50)]
    assert lowest_surface(task, g) == pytest.approx(min(heights))
    # By hand: the lowest face of the base mount's boxes (axis-aligned in the world-aligned base frame).
    chains = [derive(g, g.random(rng, 1), low).chain() for _ in range(20)]
    faces = [b.T_joint_body[2, 3] + T[2, 3] - 0.5 * size[2] + low[2]
             for c in chains for b in c.bodies if b.name == "base" for size, T in b.boxes]
    assert lowest_surface(task, g) == pytest.approx(min(faces) if faces else low[2])


def test_the_progress_bar_counts_the_designs_pareto_json_lists(tmp_path: Path) -> None:
    """One joint on a fixed base: 16 designs, so 60 random trials repeat many of them."""
    import configurator as cf
    from configurator.cli._solve import Progress

    text = two_joint_task("dup", 60).replace("joints = [2]", "joints = [1]").replace("x = [-0.2, 0.0]", "x = [0.0, 0.0]")
    (tmp_path / "dup.toml").write_text(text)
    progress = Progress(60, quiet=True)
    run = cf.solve(cf.load_task(tmp_path / "dup.toml"), out=tmp_path / "run", on_trial=progress, recording=False)
    designs = json.loads((tmp_path / "run" / "pareto.json").read_text())["designs"]
    feasible = [r for r in run.trials() if r.feasible]
    assert len({r.design.key() for r in feasible}) < len(feasible)  # repeats happened
    assert sorted(r.number for r in progress.front) == sorted(d["trial"] for d in designs)
    # What the bar counted before: every feasible point, repeats included.
    assert len(cf.non_dominated([(r.result.e_x, r.result.e_tau) for r in feasible])) > len(designs)


def test_pareto_png_scale_and_marks_read_back_from_the_figure(lighting_run: dict) -> None:
    import configurator as cf
    from configurator.results._plot import pareto_figure

    run = cf.open_run(lighting_run["run"])
    front = lighting_run["front"]
    fig = pareto_figure(run.task, run.trials(), front)
    assert fig.get_size_inches()[0] * fig.dpi >= 1200
    (ax,) = fig.axes  # one panel: lighting has one joint count
    assert ax.get_xscale() == "symlog"
    assert any(list(line.get_xdata()) == [REACHED, REACHED] for line in ax.get_lines())
    rec = front["recommended"]
    star = [c for c in ax.collections if c.get_label() == f"recommended: trial {rec['trial']}"]
    assert len(star) == 1 and np.allclose(star[0].get_offsets(), [[rec["e_x"], rec["e_tau"]]])
    assert [t.get_text() for t in ax.texts] == [f"trial {rec['trial']}"]
    # Every design of the front and every feasible design is inside the axes.
    lo, hi = ax.get_xlim()
    assert all(lo <= d["e_x"] <= hi for d in front["designs"])
    from PIL import Image

    assert Image.open(lighting_run["run"] / "pareto.png").size[0] >= 1200


def test_an_empty_front_plots_without_library_warnings(tmp_path: Path) -> None:
    import configurator as cf
    from configurator.results._plot import pareto_plot

    task = cf.load_task(ROOT / "examples" / "lighting.toml").with_overrides(joints="2,3")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig = pareto_plot(tmp_path / "pareto.png", task, [], {"designs": [], "recommended": None})
    assert len(fig.axes) == 2 and (tmp_path / "pareto.png").is_file()


def test_version_and_every_sampler_in_the_help(capsys: pytest.CaptureFixture) -> None:
    from importlib.metadata import version

    import configurator as cf

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out == f"configurator {version('configurator')}\n"
    with pytest.raises(SystemExit):
        main(["solve", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert f"one of {', '.join(cf.SAMPLERS)}; default tpe" in help_text


def test_the_instructions_give_each_target_posture_in_degrees(lighting_run: dict) -> None:
    """The angles in designs/trial-N.md put pinocchio's end effector of the URDF on the point
    the IK reached (0.01 deg of rounding: well under a millimetre at this reach)."""
    import pinocchio as pin

    front, run = lighting_run["front"], lighting_run["run"]
    design = next(d for d in front["designs"] if d["trial"] == front["recommended"]["trial"])
    text = (run / design["instructions"]).read_text()
    table = text.split("## Postures", 1)[1]
    rows = [line for line in table.splitlines() if line.startswith("| target ")]
    assert len(rows) == len(design["targets"])
    model = pin.buildModelFromUrdf(str(run / design["urdf"]))
    data = model.createData()
    frame = model.getFrameId("end_effector")
    for row, target in zip(rows, design["targets"]):
        cells = [c.strip() for c in row.strip("|").split("|")]
        degrees = np.array([float(c) for c in cells[1:]])
        assert np.allclose(degrees, np.degrees([target["q"][f"joint_{i}"] for i in range(1, len(degrees) + 1)]),
                           atol=0.006)
        pin.framesForwardKinematics(model, data, np.radians(degrees))
        assert np.linalg.norm(data.oMf[frame].translation - target["reached"]) < 2e-4


def test_nothing_feasible_says_so_and_warns(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """An obstacle around the whole base box: every design collides, the front is empty. Only
    our warnings reach stderr (no library's: matplotlib's legend, Rerun's), also for the recording."""
    task = _lighting(tmp_path, 4, {"surface = true": 'surface = true\n[[environment.obstacles]]\nname = "block"\n'
                                                     "size = [6.0, 6.0, 6.0]\nposition = [0.0, 0.0, 0.0]"})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert main(["solve", str(task), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == "configurator: warning: no feasible design in 4 trials: no target is reached\n"
    assert json.loads((tmp_path / "run" / "pareto.json").read_text())["recommended"] is None
    assert main(["report", str(tmp_path / "run"), "--no-recording"]) == 0
    out = capsys.readouterr().out
    assert "0 designs on the Pareto front." in out and "No feasible design: nothing to recommend." in out
