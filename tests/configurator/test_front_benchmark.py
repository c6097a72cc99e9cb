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
    data = json.loads(built.read_text())
    assert data["commit"] == _git("rev-parse", "HEAD")
    assert data["clean"] == (_git("status", "--porcelain") == "")
    assert data["evaluation_commit"] == _git("log", "-1", "--format=%H", "--", *front.EVALUATION_PATHS,
                                              "examples/lighting.toml")
    assert [r["sampler"] for r in data["runs"]] == list(front.REFERENCE_SAMPLERS)
    assert all(r["trials"] == 15 and r["seed"] == front.REFERENCE_SEEDS for r in data["runs"])
    # The front is non-dominated, and its check designs are front designs with their own numbers.
    points = [(x, t) for x, t, _ in data["front"]]
    assert all(not (a[0] <= b[0] and a[1] <= b[1] and a != b) for a in points for b in points)
    assert 1 <= len(data["check"]) <= front.CHECK_DESIGNS
    designs = {json.dumps(d, sort_keys=True): (x, t) for x, t, d in data["front"]}
    for c in data["check"]:
        assert tuple(c["result"][:2]) == pytest.approx(designs[json.dumps(c["design"], sort_keys=True)], rel=1e-12)
    assert front.load_reference("lighting", built.parent) == points


def _doctored(built: Path, tmp_path: Path, change) -> Path:
    data = json.loads(built.read_text())
    change(data)
    (tmp_path / "lighting.json").write_text(json.dumps(data))
    return tmp_path


def test_a_check_result_off_beyond_the_tolerance_refuses_the_reference(front, built: Path, tmp_path: Path) -> None:
    def off(factor: float):
        def change(data: dict) -> None:
            result = max((c["result"] for c in data["check"]), key=lambda r: r[1])  # E_tau > 0
            result[1] *= factor
        return change

    # Within 1e-6 relative (compiled code's last digits): accepted.
    assert front.load_reference("lighting", _doctored(built, tmp_path, off(1 + 1e-8)))
    with pytest.raises(front.StaleReference, match="rebuild it: python benchmarks/front.py --build-reference") as e:
        front.load_reference("lighting", _doctored(built, tmp_path, off(1 + 1e-5)))
    assert "\n" not in str(e.value)


def test_another_evaluation_commit_refuses_the_reference(front, built: Path, tmp_path: Path) -> None:
    def older(data: dict) -> None:
        data["evaluation_commit"] = _git("rev-list", "--max-parents=0", "HEAD").splitlines()[0]

    with pytest.raises(front.StaleReference, match="made with the evaluation code of .*rebuild it"):
        front.load_reference("lighting", _doctored(built, tmp_path, older))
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
