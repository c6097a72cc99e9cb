"""Re-derive every number of a run's ``pareto.json`` from the URDFs it wrote, with pinocchio and
coal only: none of the project's kinematics, torque or overlap code is used here.

Per design and target posture ``q``: ``q`` within the URDF's joint limits; the end effector's
position (pinocchio forward kinematics of the ``end_effector`` frame) against ``reached``; its
distance to ``position`` against ``error``; ``computeGeneralizedGravity`` against ``torque``; the
sums against ``e_x`` and ``e_tau``; ``|tau| <= effort`` (the URDF's rated torque) against
``within_rating``; and the collision pairs (:mod:`._urdf_parts`) and the environment written in
``pareto.json`` with coal's signed distances: no pair may penetrate beyond its allowance, and the
least distance plus allowance over all postures must equal the reported ``clearance``.
With ``[motion]``, the design's motion file too (:mod:`._motion`).
Everything must agree to :data:`TOLERANCE`.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._errors import ConfiguratorError
from .._files import PARETO_NAME
from ._motion import verify_motion
from ._urdf_parts import PartTree, part_tree

TOLERANCE = 1e-6  #: [m], [N m], [rad]: the largest disagreement that passes


@dataclass(frozen=True)
class DesignCheck:
    """The outcome for one design: its trial, the postures checked and what disagreed."""

    trial: int
    postures: int
    problems: tuple[str, ...]
    clearance: float


def _signed_distance(shape_a: Any, T_a: Any, shape_b: Any, T_b: Any) -> float:
    import coal

    request = coal.DistanceRequest()
    request.gjk_tolerance = request.epa_tolerance = 1e-10
    return float(coal.distance(shape_a, T_a, shape_b, T_b, request, coal.DistanceResult()))


def _point_box(point: np.ndarray, size: np.ndarray, R: np.ndarray, p: np.ndarray) -> float:
    """Signed distance [m] of a point to a box: outside the distance, inside minus the depth."""
    local = R.T @ (point - p)
    excess = np.abs(local) - 0.5 * size
    return float(np.linalg.norm(np.maximum(excess, 0.0)) if np.any(excess > 0) else np.max(excess))


class _Environment:
    """The fixed bodies written in pareto.json, as coal shapes."""

    def __init__(self, data: dict[str, Any], surface_z: float | None) -> None:
        import coal

        self.obstacles = [(o["name"], coal.Box(*o["size"]), np.array(o["size"], float),
                           np.array(o["rotation"], float), np.array(o["position"], float))
                          for o in data.get("obstacles", [])]
        self.surface = None if surface_z is None else coal.Halfspace(np.array([0.0, 0.0, 1.0]), float(surface_z))


def verify_design(run_dir: Path, design: dict[str, Any], joint_overlap: float, environment: dict[str, Any]) -> DesignCheck:
    """Check one design of ``pareto.json`` against its URDF (see the module docstring)."""
    import coal
    import pinocchio as pin

    urdf = run_dir / design["urdf"]
    model = pin.buildModelFromUrdf(str(urdf))
    geom = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.COLLISION)
    data, gdata = model.createData(), pin.GeometryData(geom)
    tree = part_tree(urdf)
    env = _Environment(environment, design.get("surface_z"))
    ee = model.getFrameId("end_effector")
    base_frame = model.getFrameId(tree.base)
    links = [model.frames[g.parentFrame].name for g in geom.geometryObjects]
    problems: list[str] = []
    pairs = [(i, j, tree.allowance(links[i], links[j], joint_overlap))
             for i in range(len(links)) for j in range(i + 1, len(links))]
    pairs = [(i, j, a) for i, j, a in pairs if a is not None]
    on_surface = [(i, tree.allowance(tree.base, links[i], joint_overlap)) for i in range(len(links)) if links[i] != tree.base]
    on_surface = [(i, 0.0 if a is None else a) for i, a in on_surface]

    e_x = e_tau = 0.0
    worst_rating = -math.inf
    clearance = math.inf
    for k, target in enumerate(design["targets"]):
        q = np.zeros(model.nq)
        for name, angle in target["q"].items():
            q[model.joints[model.getJointId(name)].idx_q] = angle
        where = f"target {k}"
        lo, hi = model.lowerPositionLimit, model.upperPositionLimit
        if np.any(q < lo - TOLERANCE) or np.any(q > hi + TOLERANCE):
            problems.append(f"{where}: q outside the URDF joint limits")
        pin.framesForwardKinematics(model, data, q)
        reached = data.oMf[ee].translation.copy()
        if np.linalg.norm(reached - np.array(target["reached"])) > TOLERANCE:
            problems.append(f"{where}: reached {np.round(target['reached'], 6).tolist()} but the URDF gives "
                            f"{np.round(reached, 6).tolist()} m")
        error = float(np.linalg.norm(reached - np.array(target["position"])))
        if abs(error - target["error"]) > TOLERANCE:
            problems.append(f"{where}: error {target['error']:.6g} m reported, {error:.6g} m from the URDF")
        tau = pin.computeGeneralizedGravity(model, data, q)
        reported = np.zeros(model.nv)
        for name, value in target["torque"].items():
            reported[model.joints[model.getJointId(name)].idx_v] = value
        if np.max(np.abs(tau - reported), initial=0.0) > TOLERANCE:
            problems.append(f"{where}: torque {np.round(reported, 6).tolist()} reported, "
                            f"{np.round(tau, 6).tolist()} N m from the URDF")
        e_x += error
        e_tau += float(np.linalg.norm(tau))
        worst_rating = max(worst_rating, float(np.max(np.abs(tau) - model.effortLimit, initial=-math.inf)))

        pin.updateGeometryPlacements(model, data, geom, gdata, q)
        placed = [coal.Transform3s(M.rotation, M.translation) for M in gdata.oMg]
        shapes = [g.geometry for g in geom.geometryObjects]
        values = [(_signed_distance(shapes[i], placed[i], shapes[j], placed[j]) + a, f"{links[i]} and {links[j]}")
                  for i, j, a in pairs]
        for name, box, size, R, p in env.obstacles:
            T = coal.Transform3s(R, p)
            values += [(_signed_distance(shapes[i], placed[i], box, T), f"{links[i]} and {name}") for i in range(len(links))]
            if tree.base not in links:  # a base mount without geometry: its origin must be outside
                values.append((_point_box(data.oMf[base_frame].translation, size, R, p), f"{tree.base} and {name}"))
        if env.surface is not None:
            values += [(_signed_distance(shapes[i], placed[i], env.surface, coal.Transform3s()) + a,
                        f"{links[i]} and the surface") for i, a in on_surface]
        for value, what in values:
            if value < -TOLERANCE:
                problems.append(f"{where}: {what} collide, {1000 * -value:.3f} mm beyond the allowance")
        clearance = min([clearance] + [v for v, _ in values])

    if abs(e_x - design["e_x"]) > TOLERANCE:
        problems.append(f"e_x {design['e_x']:.9g} m reported, {e_x:.9g} m from the URDF")
    if abs(e_tau - design["e_tau"]) > TOLERANCE:
        problems.append(f"e_tau {design['e_tau']:.9g} N m reported, {e_tau:.9g} N m from the URDF")
    if design["within_rating"] and worst_rating > TOLERANCE:
        problems.append(f"within_rating reported, but |tau| exceeds the URDF effort by {worst_rating:.6g} N m")
    if not design["within_rating"] and worst_rating < -TOLERANCE:
        problems.append("reported beyond its rating, but every |tau| is within the URDF effort")
    reported_clearance = design.get("clearance")
    expected = math.inf if reported_clearance is None else float(reported_clearance)
    if not (math.isinf(expected) and math.isinf(clearance)) and not abs(expected - clearance) <= TOLERANCE:
        problems.append(f"clearance {expected:.6g} m reported, {clearance:.6g} m from the URDF")
    problems += verify_motion(run_dir, design, joint_overlap, env, _signed_distance, _point_box, TOLERANCE)
    return DesignCheck(int(design["trial"]), len(design["targets"]), tuple(problems), clearance)


def verify_run(run_dir: str | Path) -> list[DesignCheck]:
    """Check every design of a run folder's ``pareto.json``."""
    run_dir = Path(run_dir)
    path = run_dir / PARETO_NAME
    try:
        front = json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfiguratorError(f"{path}: no such file (verify needs a run folder written by `configurator solve`)") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfiguratorError(f"{path}: not a pareto.json ({exc})") from None
    if not isinstance(front, dict) or not isinstance(front.get("designs"), list):
        raise ConfiguratorError(f"{path}: designs: must be a list of designs")
    overlap = float(front.get("joint_overlap", 0.0))
    environment = front.get("environment") or {}
    out = []
    for design in front["designs"]:
        try:
            out.append(verify_design(run_dir, design, overlap, environment))
        except (KeyError, TypeError, ValueError, OSError, RuntimeError) as exc:
            out.append(DesignCheck(int(design.get("trial", -1)), 0, (f"cannot be checked: {type(exc).__name__}: {exc}",),
                                   math.nan))
    return out


def verify_command(args: argparse.Namespace) -> int:
    """``configurator verify RUN_DIR``: one line per design with a problem, then a summary;
    exit status 1 when anything disagrees."""
    checks = verify_run(args.run_dir)
    bad = [c for c in checks if c.problems]
    for c in bad:
        print(f"trial {c.trial}: " + "; ".join(c.problems))
    postures = sum(c.postures for c in checks)
    verdict = "all agree with the URDFs" if not bad else f"{len(bad)} disagree beyond {TOLERANCE:g}"
    print(f"verify {args.run_dir}: {len(checks)} designs, {postures} postures (pinocchio + coal): {verdict}")
    return 1 if bad else 0
