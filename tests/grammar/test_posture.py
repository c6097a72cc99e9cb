"""Collisions at any posture: the project's check against coal on the URDF's own collision boxes.

The reference is independent of ``grammar._posture``: pinocchio places the boxes of the URDF the
grammar writes, coal gives their signed distances (negative = penetration depth), and the pair
rules come from the URDF's tree (:mod:`configurator.verify._urdf_parts`), not from the assembly.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from configurator.verify._urdf_parts import part_tree
from grammar import Derivation, Environment, Obstacle, PostureCheck, derive, rotation_from_rpy, urdf_string
from grammar._distance import box_distances
from grammar._overlap import TOLERANCE
from grammar._spatial import homogeneous
from testkit import assembly, grammar_of


def _coal_reference(a, chain, environment: Environment, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(P,) largest penetration beyond the allowance and (P,) least distance + allowance, from
    the URDF with pinocchio and coal."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "robot.urdf"
        path.write_text(urdf_string(a, chain.payload))
        model = pin.buildModelFromUrdf(str(path))
        geom = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.COLLISION)
        tree = part_tree(path)
    data, gdata = model.createData(), pin.GeometryData(geom)
    links = [model.frames[g.parentFrame].name for g in geom.geometryObjects]
    overlap = float(a.grammar.catalog.joint_overlap)
    surface = environment.surface_height(chain)
    request = coal.DistanceRequest()
    request.gjk_tolerance = request.epa_tolerance = 1e-10
    excess, clearance = [], []
    for q in Q:
        pin.updateGeometryPlacements(model, data, geom, gdata, q)
        placed = [(g.geometry, coal.Transform3s(M.rotation, M.translation)) for g, M in zip(geom.geometryObjects, gdata.oMg)]
        values = []
        for i in range(len(links)):
            for j in range(i + 1, len(links)):
                allowed = tree.allowance(links[i], links[j], overlap)
                if allowed is not None:
                    values.append(coal.distance(*placed[i], *placed[j], request, coal.DistanceResult()) + allowed)
            for o in environment.obstacles:
                T = coal.Transform3s(o.T_world_box[:3, :3], o.T_world_box[:3, 3])
                values.append(coal.distance(*placed[i], coal.Box(*o.size), T, request, coal.DistanceResult()))
            if surface is not None and links[i] != tree.base:
                allowed = tree.allowance(tree.base, links[i], overlap) or 0.0
                plane = coal.Halfspace(np.array([0.0, 0.0, 1.0]), surface)
                values.append(coal.distance(*placed[i], plane, coal.Transform3s(), request, coal.DistanceResult()) + allowed)
        clearance.append(min(values, default=math.inf))
        excess.append(max([0.0] + [-v for v in values]))
    return np.array(excess), np.array(clearance)


@settings(max_examples=40)
@given(catalog=st.sampled_from(["actuator_module", "general"]), seed=st.integers(0, 2**32 - 1),
       joints=st.integers(1, 5), surface=st.sampled_from([None, "base", -0.05]),
       obstacle=st.tuples(st.floats(-0.4, 0.4), st.floats(-0.4, 0.4), st.floats(0.0, 0.5), st.floats(0.05, 0.4),
                          st.floats(-180, 180)))
# A box straight above a boxless base's stand-in point: both bounds of that pair are its exact
# distance, rounded apart by a last digit; the clearance was inf instead of 0.35 m.
@example(catalog="general", seed=629, joints=1, surface=None, obstacle=(0.0, 0.0, 0.5, 0.25, 1.0))
def test_posture_check_agrees_with_coal_on_the_urdf(catalog, seed, joints, surface, obstacle) -> None:
    a = assembly(catalog, seed, joints, (0.0, 0.0, 0.0))
    chain = a.chain()
    x, y, z, edge, yaw = obstacle
    wall = Obstacle("wall", np.array([edge, 0.5 * edge, 0.3]), homogeneous(rotation_from_rpy(0, 0, math.radians(yaw)), (x, y, z)))
    env = Environment(surface, (wall,))
    Q = np.random.default_rng(seed).uniform(chain.lower, chain.upper, size=(4, chain.dof))
    Q[0] = 0.0
    check = PostureCheck(a, chain, env)
    ref_excess, ref_clearance = _coal_reference(a, chain, env, Q)
    excess, clearance = check.excess(Q), check.clearance(Q)
    finite = np.isfinite(ref_clearance)
    assert np.array_equal(finite, np.isfinite(clearance))
    # coal's GJK/EPA run to 1e-10 m here; our distances are exact: 1e-6 m (the project's
    # collision TOLERANCE) is the agreement that matters, and far above both roundings.
    assert np.allclose(clearance[finite], ref_clearance[finite], atol=TOLERANCE, rtol=0)
    for mine, ref in zip(excess, ref_excess):
        # Within 1e-7 m of the flagging threshold the two may fall on either side of it.
        if ref > TOLERANCE + 1e-7:
            assert mine == pytest.approx(ref, abs=1e-6)
        elif ref < TOLERANCE - 1e-7:
            assert mine == 0.0


def test_report_names_the_parts_the_obstacle_and_the_surface() -> None:
    g = grammar_of("general")
    # One yaw joint, its link hanging straight down 0.3 m from the base: through the surface.
    hanging = derive(g, Derivation("axis_z0", ("link_nz@origin",), (0.3,)), (0.0, 0.0, 0.0))
    report = PostureCheck(hanging, environment=Environment()).report(np.zeros(1))
    (o,) = report.overlaps
    assert (o.part_a, o.part_b) == ("attachment_1", "surface")
    assert o.depth == pytest.approx(0.3) and o.allowed == pytest.approx(0.075)
    assert PostureCheck(hanging, environment=Environment(surface=None)).report(np.zeros(1)).feasible
    box = Obstacle("post", np.array([0.1, 0.1, 0.1]), homogeneous(np.eye(3), (0.0, 0.0, -0.25)))
    report = PostureCheck(hanging, environment=Environment(None, (box,))).report(np.zeros(1))
    assert [(o.part_a, o.part_b) for o in report.overlaps] == [("attachment_1", "post")]
    # The base point of a base mount without boxes inside an obstacle: a base inside it.
    around = Obstacle("block", np.array([0.2, 0.2, 0.2]), homogeneous(np.eye(3), (0.0, 0.0, 0.5)))
    inside = derive(g, Derivation("axis_z0", ("link_pz@origin",), (0.3,)), (0.0, 0.0, 0.5))
    names = {(o.part_a, o.part_b) for o in PostureCheck(inside, environment=Environment(None, (around,))).report([0.0]).overlaps}
    assert ("base", "block") in names


def test_box_distance_of_two_cubes_is_exact() -> None:
    # Two unit cubes, one turned 45 deg about z and moved along x: its edge is nearest.
    size = np.ones((1, 3))
    turned = homogeneous(rotation_from_rpy(0, 0, math.pi / 4), (2.0, 0.0, 0.0))[None]
    expected = 2.0 - 0.5 - math.sqrt(0.5)
    assert box_distances(size, np.eye(4)[None], size, turned)[0] == pytest.approx(expected, abs=1e-12)
