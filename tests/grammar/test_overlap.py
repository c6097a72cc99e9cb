"""The overlap constraint: the box-box test against coal, and hand-built assemblies in both catalogs."""

from __future__ import annotations

import dataclasses
import itertools

import coal
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from grammar import (
    Assembly,
    Derivation,
    Grammar,
    Overlap,
    OverlapReport,
    check_overlaps,
    derive,
    load_catalog,
    resolve_catalog_path,
)
from grammar._overlap import TOLERANCE, _allowances, obb_depths

THICKNESS = 0.15  # [m] the general catalog's link cross-section
JOINT_OVERLAP = 0.075  # [m] its catalog.joint_overlap


@pytest.fixture(scope="module")
def general() -> Grammar:
    return Grammar(load_catalog(resolve_catalog_path("general")))


@pytest.fixture(scope="module")
def actuator() -> Grammar:
    return Grammar(load_catalog(resolve_catalog_path("actuator_module")))


def build(grammar: Grammar, base: str, links: tuple[str, ...], lengths: tuple[float | None, ...] | None = None) -> Assembly:
    return derive(grammar, Derivation(base, links, lengths or (None,) * len(links)))


def pairs(report: OverlapReport) -> list[tuple[str, str]]:
    return [(o.part_a, o.part_b) for o in report.overlaps]


# --------------------------------------------------------------------------- the box-box test

RNG_SEED = 20240613


def random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` uniformly random proper rotations (QR of Gaussian matrices, signs fixed)."""
    Q, R = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    Q = Q * np.sign(np.diagonal(R, axis1=1, axis2=2))[:, None, :]
    Q[np.linalg.det(Q) < 0, :, 0] *= -1.0
    return Q


def poses(rotations: np.ndarray, positions: np.ndarray) -> np.ndarray:
    T = np.tile(np.eye(4), (len(rotations), 1, 1))
    T[:, :3, :3], T[:, :3, 3] = rotations, positions
    return T


def coal_contact(size_a: np.ndarray, T_a: np.ndarray, size_b: np.ndarray, T_b: np.ndarray) -> tuple[bool, float, float]:
    """(collide, penetration depth [m] >= 0, signed distance [m]) from coal's GJK/EPA."""
    A = coal.Transform3s(T_a[:3, :3].copy(), T_a[:3, 3].copy())
    B = coal.Transform3s(T_b[:3, :3].copy(), T_b[:3, 3].copy())
    box_a, box_b = coal.Box(*size_a), coal.Box(*size_b)
    request = coal.CollisionRequest()
    request.enable_contact = True
    result = coal.CollisionResult()
    hit = coal.collide(box_a, A, box_b, B, request, result) > 0
    # coal 3 reports penetration_depth as a signed distance: negative when the boxes overlap.
    depth = -result.getContact(0).penetration_depth if hit else 0.0
    distance = coal.DistanceResult()
    coal.distance(box_a, A, box_b, B, coal.DistanceRequest(), distance)
    return hit, depth, distance.min_distance


def test_sat_matches_coal_on_random_boxes() -> None:
    rng = np.random.default_rng(RNG_SEED)
    n = 1500
    size_a, size_b = rng.uniform(0.01, 0.6, (n, 3)), rng.uniform(0.01, 0.6, (n, 3))
    # Positions within about a box size of each other: roughly half the pairs overlap.
    T_a = poses(random_rotations(rng, n), rng.uniform(-0.1, 0.1, (n, 3)))
    T_b = poses(random_rotations(rng, n), rng.uniform(-0.4, 0.4, (n, 3)))
    depth = obb_depths(size_a, T_a, size_b, T_b)
    hits = 0
    for k in range(n):
        hit, coal_depth, distance = coal_contact(size_a[k], T_a[k], size_b[k], T_b[k])
        if abs(distance) > 1e-6:  # coal's own tolerance makes grazing contacts either way
            assert hit == (depth[k] > 0.0), (k, depth[k], distance)
        if hit:
            hits += 1
            assert depth[k] == pytest.approx(coal_depth, abs=1e-6)
    assert 0.3 * n < hits < 0.8 * n  # the sample exercises both outcomes


def quarter_turns() -> list[np.ndarray]:
    """The 24 proper rotations that map axes onto axes."""
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((-1.0, 1.0), repeat=3):
            R = np.zeros((3, 3))
            R[range(3), perm] = signs
            if np.linalg.det(R) > 0:
                out.append(R)
    return out


def test_sat_equals_aabb_depth_for_axis_aligned_boxes() -> None:
    rng = np.random.default_rng(RNG_SEED + 1)
    turns = quarter_turns()
    n = 3000
    # Sizes and positions on a 5 cm grid: many pairs touch exactly, face to face or edge to edge.
    size_a, size_b = 0.05 * rng.integers(1, 8, (n, 3)), 0.05 * rng.integers(1, 8, (n, 3))
    R_a = np.array([turns[i] for i in rng.integers(len(turns), size=n)])
    R_b = np.array([turns[i] for i in rng.integers(len(turns), size=n)])
    T_a = poses(R_a, 0.025 * rng.integers(-4, 5, (n, 3)))
    T_b = poses(R_b, 0.025 * rng.integers(-8, 9, (n, 3)))
    depth = obb_depths(size_a, T_a, size_b, T_b)
    half_a = np.abs(R_a) @ (size_a / 2)[:, :, None]
    half_b = np.abs(R_b) @ (size_b / 2)[:, :, None]
    interval = (half_a + half_b)[:, :, 0] - np.abs(T_b[:, :3, 3] - T_a[:, :3, 3])
    expected = np.maximum(interval.min(axis=1), 0.0)
    np.testing.assert_allclose(depth, expected, atol=1e-12)
    touching = np.isclose(interval.min(axis=1), 0.0, atol=1e-12)
    assert touching.sum() > 100 and np.all(depth[touching] < 1e-12)


def test_sat_is_robust_for_parallel_and_nearly_parallel_boxes() -> None:
    size = np.array([[0.3, 0.2, 0.1]])
    I = poses(np.eye(3)[None], np.zeros((1, 3)))
    # A box on itself: the cheapest way out is along its shortest edge.
    assert obb_depths(size, I, size, I)[0] == pytest.approx(0.1)
    # Face to face, then turned by an angle too small for the edge-edge axes to be trusted.
    for angle in (0.0, 1e-12, 1e-8, 1e-4):
        c, s = np.cos(angle), np.sin(angle)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        touching = poses(Rz[None], np.array([[0.0, 0.0, 0.1]]))
        assert obb_depths(size, I, size, touching)[0] <= 1e-6
        sunk = poses(Rz[None], np.array([[0.0, 0.0, 0.09]]))
        assert obb_depths(size, I, size, sunk)[0] == pytest.approx(0.01, abs=1e-6)


# --------------------------------------------------------------------------- which pairs, which allowance

@pytest.mark.parametrize("catalog", ["general", "actuator"])
def test_allowances_follow_graph_distance(catalog: str, request: pytest.FixtureRequest) -> None:
    grammar: Grammar = request.getfixturevalue(catalog)
    rng = np.random.default_rng(RNG_SEED + 2)
    for _ in range(5):
        assembly = derive(grammar, grammar.random(rng, 4))
        names = [b.name for b in assembly.chain().bodies if b.boxes]
        allowed = _allowances(assembly, names)
        for (i, a), (j, b) in itertools.combinations(enumerate(names), 2):
            distance = assembly.adjacency_distance(a, b)
            if distance == 1:
                assert np.isnan(allowed[i, j]), (a, b)
            elif distance == 2 and a.startswith("attachment") and b.startswith("attachment"):
                # The links on either side of one joint.
                assert allowed[i, j] == grammar.catalog.joint_overlap, (a, b)
            else:
                assert allowed[i, j] == 0.0, (a, b, distance)


# Overlapping derivations from the hand-built tests below, so that the reference sees them too.
PINNED = {
    "general": [
        Derivation("axis_z0", ("link_px/origin/axis_z0", "link_nx@origin"), (0.4, 0.12)),
        Derivation("axis_z0", ("link_px/origin/axis_z0", "link_py/origin/axis_z0", "link_nx/origin/axis_z0",
                               "link_ny/origin/axis_z0", "link_px@origin"), (0.5, 0.3, 0.3, 0.5, 0.1)),
    ],
    "actuator": [
        Derivation("upright", ("attachment_2_elbow_110/both_ends/r0", "attachment_2_elbow_160/both_ends/r90",
                               "attachment_1/shaft_b/r0", "attachment_2_straight_150@both_ends"), (None,) * 4),
        Derivation("side", ("attachment_1/shaft_a/r180", "attachment_1/shaft_b/r0", "attachment_1/shaft_b/r180",
                            "attachment_1@shaft_b"), (None,) * 4),
    ],
}


@pytest.mark.parametrize("catalog", ["general", "actuator"])
def test_check_matches_a_pairwise_coal_reference(catalog: str, request: pytest.FixtureRequest) -> None:
    """Every part pair, every box pair, through coal: the same pairs flagged, the same depths."""
    grammar: Grammar = request.getfixturevalue(catalog)
    rng = np.random.default_rng(RNG_SEED + 3)
    flagged_total = grazing_total = 0
    derivations = [grammar.random(rng, 5) for _ in range(40)] + PINNED[catalog]
    for derivation in derivations:
        assembly = derive(grammar, derivation)
        chain = assembly.chain()
        world = chain.body_poses(np.zeros(chain.dof))
        boxed = [(b, T) for b, T in zip(chain.bodies, world) if b.boxes]
        expected, grazing = {}, set()
        for (a, T_a), (b, T_b) in itertools.combinations(boxed, 2):
            distance = assembly.adjacency_distance(a.name, b.name)
            if distance == 1:
                continue
            allowed = grammar.catalog.joint_overlap if distance == 2 else 0.0
            depth = max(
                coal_contact(sa, T_a @ Ta, sb, T_b @ Tb)[1] for (sa, Ta), (sb, Tb) in itertools.product(a.boxes, b.boxes)
            )
            if abs(depth - allowed) < 1e-5:
                # Mating faces and the general catalog's elbow corners sit exactly at their
                # allowance; coal rounds those either way, the checker must pass them.
                grazing.add((a.name, b.name))
            elif depth > allowed:
                expected[(a.name, b.name)] = (depth, allowed)
        report = check_overlaps(assembly, chain=chain)
        assert pairs(report) == list(expected)
        assert not grazing & set(pairs(report))
        grazing_total += len(grazing)
        for o in report.overlaps:
            assert o.depth == pytest.approx(expected[(o.part_a, o.part_b)][0], abs=1e-6)
            assert o.allowed == expected[(o.part_a, o.part_b)][1]
        assert report.violation == pytest.approx(sum(d - a for d, a in expected.values()), abs=1e-5)
        flagged_total += len(expected)
    assert grazing_total > 0  # exact contacts were exercised
    assert flagged_total > len(PINNED[catalog])


# --------------------------------------------------------------------------- general catalog

def test_general_straight_chain_is_clean(general: Grammar) -> None:
    # axis_z0 and axis_y0 keep the next frame's x along this one's: the links line up end to end.
    assembly = build(general, "axis_z0", ("link_px/origin/axis_z0", "link_px/origin/axis_y0", "link_px@origin"),
                     (0.3, 0.2, 0.4))
    report = check_overlaps(assembly)
    assert report == OverlapReport((), 0.0) and report.feasible


def test_general_straight_chain_touches_without_allowance(general: Grammar) -> None:
    """With joint_overlap = 0 the end-to-end links still pass: they touch, face to face."""
    strict = Grammar(dataclasses.replace(general.catalog, joint_overlap=0.0))
    assembly = build(strict, "axis_z0", ("link_px/origin/axis_z0", "link_px/origin/axis_y0", "link_px@origin"),
                     (0.3, 0.2, 0.4))
    assert check_overlaps(assembly).feasible


def test_general_elbow_is_clean_and_shares_exactly_the_allowed_corner(general: Grammar) -> None:
    links, lengths = ("link_px/origin/axis_z0", "link_py@origin"), (0.4, 0.3)
    assert check_overlaps(build(general, "axis_y90", links, lengths)).feasible
    # Without the allowance the same elbow is flagged, with the designed depth: half the thickness.
    strict = Grammar(dataclasses.replace(general.catalog, joint_overlap=0.0))
    report = check_overlaps(build(strict, "axis_y90", links, lengths))
    assert report.overlaps == (Overlap("attachment_1", "attachment_2", pytest.approx(THICKNESS / 2), 0.0),)


def fold_back(grammar: Grammar, first: float, second: float) -> Assembly:
    """Link 1 along +x, link 2 back along -x from its tip, with the same frame (axis_z0)."""
    return build(grammar, "axis_z0", ("link_px/origin/axis_z0", "link_nx@origin"), (first, second))


@settings(max_examples=60, deadline=None)
@given(st.floats(0.1, 0.6), st.floats(0.1, 0.6))
def test_general_fold_back_is_flagged_with_its_depth(first: float, second: float) -> None:
    grammar = Grammar(load_catalog(resolve_catalog_path("general")))
    report = check_overlaps(fold_back(grammar, first, second))
    # The links share min(l1, l2) along x and their whole 0.15 x 0.15 section: the shortest way
    # out is the smaller of the shared length and the thickness (sideways).
    depth = min(first, second, THICKNESS)
    assert pairs(report) == [("attachment_1", "attachment_2")]
    (overlap,) = report.overlaps
    assert overlap.depth == pytest.approx(depth, abs=1e-9)
    assert overlap.allowed == JOINT_OVERLAP
    assert report.violation == pytest.approx(depth - JOINT_OVERLAP, abs=1e-9)
    assert not report.feasible


def test_general_fold_back_is_clean_once_the_joint_turns(general: Grammar) -> None:
    # Joint 2 turned 90 deg about its z: link 2 leaves along -y, an ordinary elbow.
    assert check_overlaps(fold_back(general, 0.4, 0.4), q=[0.0, np.pi / 2]).feasible
    with pytest.raises(ValueError, match="2 joint angles"):
        check_overlaps(fold_back(general, 0.4, 0.4), q=[0.0])


def test_general_square_spiral_crossing_link_one_is_flagged(general: Grammar) -> None:
    # +x 0.5, +y 0.3, -x 0.3, then -y 0.5 down through the middle of link 1, then a short +x.
    links = ("link_px/origin/axis_z0", "link_py/origin/axis_z0", "link_nx/origin/axis_z0", "link_ny/origin/axis_z0",
             "link_px@origin")
    report = check_overlaps(build(general, "axis_z0", links, (0.5, 0.3, 0.3, 0.5, 0.1)))
    # Link 4 crosses link 1 square on, over their whole thickness; the elbows are allowed.
    assert report.overlaps == (Overlap("attachment_1", "attachment_4", pytest.approx(THICKNESS), 0.0),)
    assert report.violation == pytest.approx(THICKNESS)


def test_general_violation_is_zero_iff_feasible_and_grows_with_the_fold(general: Grammar) -> None:
    lengths = np.linspace(0.1, 0.6, 11)
    violations = [check_overlaps(fold_back(general, 0.6, l)).violation for l in lengths]
    assert all(v > 0 for v in violations)
    # Deeper folds never violate less; below the link thickness every extra cm counts.
    assert all(b >= a - 1e-12 for a, b in zip(violations, violations[1:]))
    assert violations[1] > violations[0]
    rng = np.random.default_rng(RNG_SEED + 4)
    for _ in range(200):
        report = check_overlaps(derive(general, general.random(rng, 4)))
        assert (report.violation == 0.0) == report.feasible
        assert report.violation >= 0.0
        assert report.violation == pytest.approx(sum(o.depth - o.allowed for o in report.overlaps))


# --------------------------------------------------------------------------- actuator module catalog

def test_actuator_upright_straight_chain_is_clean(actuator: Grammar) -> None:
    links = ("attachment_2_straight_100/both_ends/r0", "attachment_2_straight_60/both_ends/r0",
             "attachment_2_straight_150@both_ends")
    assembly = build(actuator, "upright", links)
    report = check_overlaps(assembly)
    assert report.feasible and report.violation == 0.0
    # A payload body (no boxes) on a reused chain changes nothing.
    assert check_overlaps(assembly, chain=assembly.chain().with_payload(0.5)) == report


def test_actuator_mating_faces_have_zero_depth(actuator: Grammar) -> None:
    """Module on base plate, brackets on module sides, modules on brackets: all touch, none sink in."""
    rng = np.random.default_rng(RNG_SEED + 5)
    for _ in range(20):
        assembly = derive(actuator, actuator.random(rng, 3))
        chain = assembly.chain()
        world = dict(zip((b.name for b in chain.bodies), chain.body_poses(np.zeros(chain.dof))))
        bodies = {b.name: b for b in chain.bodies}
        for a, b in assembly.graph.edges:
            for (sa, Ta), (sb, Tb) in itertools.product(bodies[a].boxes, bodies[b].boxes):
                depth = obb_depths(np.array([sa]), (world[a] @ Ta)[None], np.array([sb]), (world[b] @ Tb)[None])
                assert depth[0] < 1e-12, (a, b)


def test_actuator_long_range_face_contact_is_not_flagged(actuator: Grammar) -> None:
    # Found by searching random derivations: the fifth module comes back down beside the first
    # and lies flat against its side face (shared faces 70 x 67 mm, zero depth).
    links = ("attachment_1/shaft_b/r0", "attachment_1/shaft_a/r180", "attachment_1/shaft_b/r270",
             "attachment_2_elbow_70/both_ends/r180", "attachment_1@shaft_a")
    assembly = build(actuator, "upright", links)
    chain = assembly.chain()
    world = dict(zip((b.name for b in chain.bodies), chain.body_poses(np.zeros(chain.dof))))
    bodies = {b.name: b for b in chain.bodies}
    (s1, T1), (s5, T5) = bodies["module_1"].boxes[0], bodies["module_5"].boxes[0]
    W1, W5 = world["module_1"] @ T1, world["module_5"] @ T5
    shared = (np.abs(W1[:3, :3]) @ s1 + np.abs(W5[:3, :3]) @ s5) / 2 - np.abs(W5[:3, 3] - W1[:3, 3])
    assert sorted(np.round(shared, 6)) == [0.0, 0.067, 0.07]  # touching on one axis, shared on two
    assert check_overlaps(assembly, chain=chain).feasible


def test_actuator_bracket_coming_back_into_the_first_module_is_flagged(actuator: Grammar) -> None:
    # Up and over: two elbows carry the arm out along +x and back down, attachment_1 turns it
    # back towards the base, and the last straight bracket's web (5 mm plate at x = 7..12 mm)
    # ends up inside module 1's housing (x = -35..35 mm): 35 - 7 = 28 mm deep.
    links = ("attachment_2_elbow_110/both_ends/r0", "attachment_2_elbow_160/both_ends/r90",
             "attachment_1/shaft_b/r0", "attachment_2_straight_150@both_ends")
    report = check_overlaps(build(actuator, "upright", links))
    assert report.overlaps == (Overlap("module_1", "attachment_4", pytest.approx(0.028), 0.0),)
    assert report.violation == pytest.approx(0.028)


def test_actuator_flange_loop_back_onto_the_side_bracket_is_flagged(actuator: Grammar) -> None:
    # Four Attachment 1 flanges turn the arm up, back, down and round to the side bracket:
    # module 4's housing starts at y = 8 mm, 2 mm inside the bracket's 10 mm vertical plate.
    links = ("attachment_1/shaft_a/r180", "attachment_1/shaft_b/r0", "attachment_1/shaft_b/r180", "attachment_1@shaft_b")
    report = check_overlaps(build(actuator, "side", links))
    assert report.overlaps == (Overlap("base", "module_4", pytest.approx(0.002), 0.0),)
    assert report.violation == pytest.approx(0.002)
    assert report.violation > TOLERANCE
