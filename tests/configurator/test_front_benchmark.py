"""benchmarks/front.py's reference fronts: the stamp, the refusal of a stale one, the reference
point computed from the stored front, and the hypervolume ratio against brute force."""

from __future__ import annotations

import importlib.util
import itertools
import json
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def front():  # the benchmark script as a module (it is not part of the package)
    spec = importlib.util.spec_from_file_location("front_benchmark", ROOT / "benchmarks" / "front.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def built(front, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A lighting reference of 15 trials of each refined search, one run each."""
    folder = tmp_path_factory.mktemp("reference")
    front.build_reference(("lighting",), 15, 1, folder / "runs", folder / "fronts", say=lambda _: None)
    return folder / "fronts" / "lighting.json"


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()


def test_the_reference_is_stamped_with_the_commit_and_its_check_designs(front, built: Path) -> None:
    import configurator as cf

    data = json.loads(built.read_text())
    assert data["commit"] == _git("rev-parse", "HEAD")
    # The reference files do not count: a build writes them one task after another.
    assert data["clean"] == (_git("status", "--porcelain", "--", ".", ":(exclude)benchmarks/front_reference") == "")
    assert data["evaluation_commit"] == _git("log", "-1", "--format=%H", "--", *front.EVALUATION_PATHS,
                                              "examples/lighting.toml")
    assert [r["sampler"] for r in data["runs"]] == list(front.REFERENCE_SAMPLERS)
    assert all(r["trials"] == 15 and r["seed"] == front.REFERENCE_SEEDS for r in data["runs"])
    # The front is non-dominated, and its check designs are front designs with their own numbers.
    points = [(x, t) for x, t, _ in data["front"]]
    assert all(not (a[0] <= b[0] and a[1] <= b[1] and a != b) for a in points for b in points)
    assert len(data["check"]) == min(front.CHECK_DESIGNS, len(points))
    designs = {json.dumps(d, sort_keys=True): (x, t) for x, t, d in data["front"]}
    targets = len(cf.load_task(ROOT / "examples" / "lighting.toml").targets)
    for c in data["check"]:
        r = c["result"]
        assert (r["e_x"], r["e_tau"]) == pytest.approx(designs[json.dumps(c["design"], sort_keys=True)], rel=1e-12)
        assert r["violation"] == 0.0 and len(r["targets"]) == targets
        assert all(len(t["torque"]) == len(c["design"]["links"]) for t in r["targets"])
        # E_x is the sum of the per-target errors (to the objective's 1e-9 resolution).
        assert r["e_x"] == pytest.approx(sum(t["error"] for t in r["targets"]), abs=1e-9)
    said: list[str] = []
    assert front.load_reference("lighting", built.parent, said.append) == points
    assert said == [f"reference lighting: {len(points)} points, made at {data['commit'][:10]}"
                    f"{'' if data['clean'] else ' (uncommitted changes)'}, evaluation code of "
                    f"{data['evaluation_commit'][:10]}; {len(data['check'])} check designs agree"]


def _design(joints: int, k: int) -> dict:
    return {"base": "b", "links": ["l"] * joints, "lengths": [None] * joints, "base_xyz": [0.0, 0.0, k * 1e-3]}


def test_the_check_designs_spread_along_the_front_with_each_joint_count(front) -> None:
    # 30 points sorted by E_x: 3 joints, then 5 of 2 joints at the low-torque end.
    line = [[0.1 + k * 0.01, 5.0 - k * 0.1, _design(3 if k < 25 else 2, k)] for k in range(30)]
    picked = [line.index(next(p for p in line if p[2] == d)) for d in front.check_designs(line)]
    assert len(set(picked)) == front.CHECK_DESIGNS == 12
    assert {line[k][2]["links"].__len__() for k in picked} == {2, 3}
    assert picked[0] == 0 and picked[-1] == 29  # both ends of the front
    assert max(b - a for a, b in zip(picked, picked[1:])) <= 5  # no stretch of the front left out
    # A lone 1-joint design in the middle is checked even though the even spread would skip it.
    line[13][2] = _design(1, 13)
    assert 13 in [line.index(next(p for p in line if p[2] == d)) for d in front.check_designs(line)]
    short = line[:7]  # fewer points than check designs: all of them
    assert front.check_designs(short) == [p[2] for p in short]


def _doctored(built: Path, tmp_path: Path, change) -> Path:
    data = json.loads(built.read_text())
    change(data)
    (tmp_path / "lighting.json").write_text(json.dumps(data))
    return tmp_path


def _rebuild() -> str:
    return "; rebuild it: python benchmarks/front.py --build-reference --tasks lighting"


def test_a_stored_number_off_beyond_the_tolerance_refuses_the_reference(front, built: Path, tmp_path: Path) -> None:
    data = json.loads(built.read_text())
    # The check design with the largest torque at its last target, and that joint.
    k = max(range(len(data["check"])), key=lambda k: max(map(abs, data["check"][k]["result"]["targets"][-1]["torque"])))
    torque = data["check"][k]["result"]["targets"][-1]["torque"]
    j = max(range(len(torque)), key=lambda j: abs(torque[j]))
    target = len(data["check"][k]["result"]["targets"]) - 1

    def off(factor: float):
        def change(data: dict) -> None:
            data["check"][k]["result"]["targets"][-1]["torque"][j] *= factor
        return change

    # Within 1e-6 relative (compiled code's last digits): accepted.
    assert front.load_reference("lighting", _doctored(built, tmp_path, off(1 + 1e-8)), lambda _: None)
    with pytest.raises(front.StaleReference) as e:
        front.load_reference("lighting", _doctored(built, tmp_path, off(1 + 1e-5)), lambda _: None)
    design = data["check"][k]["design"]
    base = ", ".join(f"{v:.4f}" for v in design["base_xyz"])
    assert str(e.value) == (f"{tmp_path / 'lighting.json'}: check design {k + 1} of {len(data['check'])} "
                            f"(3 joints, links {'/'.join(design['links'])}, base ({base}) m) evaluates differently: "
                            f"result.targets[{target}].torque[{j}] was {torque[j] * (1 + 1e-5):.10g}, "
                            f"now {torque[j]:.10g}" + _rebuild())
    with pytest.raises(front.StaleReference, match="no check designs with their results"):  # the old format
        front.load_reference("lighting", _doctored(built, tmp_path, lambda d: d.update(
            check=[{"design": c["design"], "result": [c["result"]["e_x"], c["result"]["e_tau"], 0.0]}
                   for c in d["check"]])), lambda _: None)


def test_the_comparison_of_two_check_results(front) -> None:
    old = {"e_x": 0.25, "e_tau": 0.0, "targets": [{"error": 1e-3, "torque": [2.0, -0.0]}]}
    assert front.first_difference(old, old, "result") is None
    # 1e-6 relative plus 1e-9 (the resume check's numbers): 2.0 may move by 2.000001e-6.
    near = {**old, "e_tau": 5e-10, "targets": [{"error": 1e-3, "torque": [2.0 + 1.9e-6, 0.0]}]}
    assert front.first_difference(old, near, "result") is None
    far = {**old, "targets": [{"error": 1e-3, "torque": [2.0 + 2.1e-6, 0.0]}]}
    assert front.first_difference(old, far, "result") == "result.targets[0].torque[0] was 2, now 2.0000021"
    assert front.first_difference(old, {**old, "e_tau": 2e-9}, "result") == "result.e_tau was 0, now 2e-09"
    assert front.first_difference(old, {**old, "targets": []}, "result") == "result.targets had 1 entries, now 0"
    assert front.first_difference(old, {"e_x": 0.25, "targets": old["targets"]}, "r") == "r.e_tau is missing"


def test_a_changed_evaluation_refuses_the_reference(front, built: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from configurator.evaluation import _candidate

    data = json.loads(built.read_text())
    # The objectives kept to 1 mm / 1 mN m instead of 1e-9: the code computes other numbers now.
    monkeypatch.setattr(_candidate, "OBJECTIVE_RESOLUTION", 1e-3)
    # The first check design and objective (in the order the keys sort: e_tau, e_x) that the
    # rounding moves beyond 1e-6 relative, by hand.
    k, key, old = next((k, key, c["result"][key]) for k, c in enumerate(data["check"]) for key in ("e_tau", "e_x")
                       if abs(round(c["result"][key], 3) - c["result"][key]) > 1e-6 * c["result"][key] + 1e-9)
    with pytest.raises(front.StaleReference) as e:
        front.load_reference("lighting", built.parent, lambda _: None)
    assert f"check design {k + 1} of {len(data['check'])} (3 joints, " in str(e.value)
    assert str(e.value).endswith(f"evaluates differently: result.{key} was {old:.10g}, now {round(old, 3):.10g}"
                                 + _rebuild())


def test_another_evaluation_commit_alone_keeps_the_reference(front, built: Path, tmp_path: Path) -> None:
    first = _git("rev-list", "--max-parents=0", "HEAD").splitlines()[0]
    said: list[str] = []
    points = front.load_reference("lighting", _doctored(built, tmp_path, lambda d: d.update(evaluation_commit=first)),
                                  said.append)
    assert points == [(x, t) for x, t, _ in json.loads(built.read_text())["front"]]
    now = _git("log", "-1", "--format=%H", "--", *front.EVALUATION_PATHS, "examples/lighting.toml")
    assert said[0].endswith(f"evaluation code of {first[:10]}; {len(json.loads(built.read_text())['check'])} check "
                            f"designs agree; the evaluation code changed since (now {now[:10]}), its numbers did not")
    with pytest.raises(front.StaleReference, match="no reference front for monitor"):
        front.load_reference("monitor", tmp_path)


def test_the_reference_point_follows_from_the_stored_front(front, built: Path) -> None:
    points = front.load_reference("lighting", built.parent)
    ref = front.reference_point("lighting", points)
    assert ref == pytest.approx((1.1 * max(x for x, _ in points), 1.1 * max(t for _, t in points)))
    # The floor: a front that is one ideal point still has a box (1 mm per target, 1e-3 N m).
    import configurator as cf

    for name in ("lighting", "general_target3"):
        targets = len(cf.load_task(ROOT / "examples" / f"{name}.toml").targets)
        assert front.reference_point(name, [(0.0, 0.0)]) == pytest.approx((1e-3 * targets, 1e-3))
        assert front.reference_point(name, [(0.5, 2e-4)]) == pytest.approx((0.55, 1e-3))


def _brute_force_area(points: list[tuple[float, float]], ref: tuple[float, float]) -> float:
    """The area dominated by ``points`` within ``ref``: every cell of the grid the points' coordinates
    make is inside or outside the union of the boxes [x, ref_x] x [t, ref_t]."""
    xs = sorted({x for x, _ in points if x < ref[0]} | {ref[0]})
    ts = sorted({t for _, t in points if t < ref[1]} | {ref[1]})
    area = 0.0
    for (x0, x1), (t0, t1) in itertools.product(zip(xs, xs[1:]), zip(ts, ts[1:])):
        if any(x <= x0 and t <= t0 for x, t in points):
            area += (x1 - x0) * (t1 - t0)
    return area


def test_the_ratio_is_the_hypervolume_over_the_reference_fronts(front) -> None:
    reference = [(0.1, 4.0), (0.3, 2.0), (0.6, 1.0), (0.9, 0.5)]
    ref = (1.0, 5.0)
    best = _brute_force_area([(x / ref[0], t / ref[1]) for x, t in reference], (1.0, 1.0))
    assert front.ratio(reference, ref, 1.0) == pytest.approx(best, rel=1e-12)
    found = [(0.2, 4.5), (0.3, 2.5), (0.7, 1.2), (0.5, 3.0), (1.2, 0.1)]  # dominated and outside points too
    scaled = [(x / ref[0], t / ref[1]) for x, t in found]
    assert front.ratio(found, ref, best) == pytest.approx(_brute_force_area(scaled, (1.0, 1.0)) / best, rel=1e-12)
    assert front.ratio([], ref, best) == 0.0
