"""The MJCF of a design, compiled by MuJoCo, against its URDF in pinocchio: two engines, two
files, one robot.

Compared (each to :data:`TOLERANCE` relative to ``max(1, |value|)``): total mass; per rigid
group (the parts that move with one joint, and those fixed to the world) its mass, centre of
mass and inertia tensor about it, both in the world frame (MuJoCo stores principal moments and
a rotation, pinocchio the tensor in the joint frame); the pose of every body and of the end
effector at random postures and at the keyframes; the gravity torques (``mj_inverse`` with
contacts and constraints off and qvel = qacc = 0 against ``computeGeneralizedGravity``); joint
limits and the actuators' force range against the URDF's effort.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._mjcf import ROOT_BODY

#: Relative tolerance: both files hold every number to the last bit, so what remains is the
#: rounding of two different algorithms (MuJoCo's inertia diagonalisation, quaternions against
#: pinocchio's rotation matrices), measured at or below 1e-15 here.
TOLERANCE = 1e-9


@dataclass
class CrossCheck:
    """What disagreed (``problems``: the first disagreement of each quantity) and the largest
    relative deviation per quantity."""

    problems: list[str] = field(default_factory=list)
    deviation: dict[str, float] = field(default_factory=dict)

    def compare(self, what: str, mujoco_value: Any, pinocchio_value: Any, where: str = "") -> None:
        a, b = np.asarray(mujoco_value, dtype=float), np.asarray(pinocchio_value, dtype=float)
        scale = np.maximum(1.0, np.maximum(np.abs(a), np.abs(b)))
        dev = float(np.max(np.abs(a - b) / scale, initial=0.0))
        self.deviation[what] = max(self.deviation.get(what, 0.0), dev)
        if not dev <= TOLERANCE and not any(p.startswith(what) for p in self.problems):  # the first per quantity
            self.problems.append(f"{what}{' at ' + where if where else ''}: MuJoCo {np.round(a, 9).tolist()}, "
                                 f"pinocchio {np.round(b, 9).tolist()}")


def _group_inertia(masses: np.ndarray, coms: np.ndarray, inertias: list[np.ndarray]) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, com, inertia about the com) of rigid bodies given in one frame."""
    total = float(masses.sum())
    com = (masses[:, None] * coms).sum(axis=0) / total if total > 0.0 else np.zeros(3)
    inertia = np.zeros((3, 3))
    for m, c, I in zip(masses, coms, inertias):
        r = c - com
        inertia += I + m * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
    return total, com, inertia


def cross_check(mjcf: str | Path, urdf: str | Path, postures: int = 20, seed: int = 0) -> CrossCheck:
    """Compare the MJCF file ``mjcf`` with the URDF file ``urdf`` at ``postures`` random
    postures (seeded by ``seed``) and the MJCF's keyframes (see the module docstring)."""
    import mujoco
    import pinocchio as pin

    model = mujoco.MjModel.from_xml_path(str(mjcf))
    data = mujoco.MjData(model)
    pmodel = pin.buildModelFromUrdf(str(urdf))
    pdata = pmodel.createData()
    out = CrossCheck()
    if model.nq != pmodel.nq:
        out.problems.append(f"joints: MuJoCo has {model.nq}, pinocchio {pmodel.nq}")
        return out
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    pj = [pmodel.getJointId(n) for n in names]
    idx = np.array([pmodel.joints[j].idx_q for j in pj], dtype=int)

    out.compare("total mass [kg]", model.body_mass.sum(), sum(I.mass for I in pmodel.inertias))
    out.compare("lower limit [rad]", model.jnt_range[:, 0], pmodel.lowerPositionLimit[idx])
    out.compare("upper limit [rad]", model.jnt_range[:, 1], pmodel.upperPositionLimit[idx])
    by_joint = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, model.actuator_trnid[a, 0]): a
                for a in range(model.nu)}
    if sorted(by_joint) != sorted(names):
        out.problems.append(f"actuators: on joints {sorted(by_joint)}, joints are {sorted(names)}")
    else:
        effort = pmodel.effortLimit[[pmodel.joints[j].idx_v for j in pj]]
        forcerange = model.actuator_forcerange[[by_joint[n] for n in names]]
        out.compare("actuator force range [N m]", np.abs(forcerange), np.stack([effort, effort], axis=1))

    rng = np.random.default_rng(seed)
    lo, hi = model.jnt_range[:, 0], model.jnt_range[:, 1]
    qs = [(f"random posture {k}", rng.uniform(lo, hi)) for k in range(postures)]
    qs += [(f"keyframe {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_KEY, k)}", model.key_qpos[k].copy())
           for k in range(model.nkey)]
    bodies = [(b, mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)) for b in range(1, model.nbody)]
    frames = {f.name: i for i, f in enumerate(pmodel.frames) if f.type == pin.FrameType.BODY}
    missing = [n for _, n in bodies if n not in frames and n != ROOT_BODY and not n.startswith(("surface", "obstacle_"))]
    if missing:
        out.problems.append(f"bodies without a URDF link: {', '.join(missing)}")
    ee_site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "end_effector")
    gravity_model = _without_contacts(model)
    gravity_data = mujoco.MjData(gravity_model)
    for where, q in qs:
        qp = np.zeros(pmodel.nq)
        qp[idx] = q
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        pin.framesForwardKinematics(pmodel, pdata, qp)
        for b, name in bodies:
            if name in frames:
                M = pdata.oMf[frames[name]]
                out.compare("body position [m]", data.xpos[b], M.translation, f"{name}, {where}")
                out.compare("body rotation", data.xmat[b].reshape(3, 3), M.rotation, f"{name}, {where}")
        M = pdata.oMf[pmodel.getFrameId("end_effector")]
        out.compare("end effector [m]", data.site_xpos[ee_site], M.translation, where)
        out.compare("end effector rotation", data.site_xmat[ee_site].reshape(3, 3), M.rotation, where)
        _compare_groups(out, model, data, pmodel, pdata, names, pj, where)

        gravity_data.qpos[:] = q
        gravity_data.qvel[:] = 0.0
        gravity_data.qacc[:] = 0.0
        mujoco.mj_inverse(gravity_model, gravity_data)
        tau = pin.computeGeneralizedGravity(pmodel, pdata, qp)
        out.compare("gravity torque [N m]", gravity_data.qfrc_inverse, tau[[pmodel.joints[j].idx_v for j in pj]], where)
    return out


def _without_contacts(model: Any) -> Any:
    """A copy of ``model`` without contacts and constraints: gravity torque by inverse dynamics."""
    import copy

    import mujoco

    m = copy.copy(model)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    return m


def _compare_groups(out: CrossCheck, model: Any, data: Any, pmodel: Any, pdata: Any, names: list[str],
                    pj: list[int], where: str) -> None:
    """Each rigid group's mass, com and inertia about it in the world frame."""
    jbody = {int(model.jnt_bodyid[k]): pj[k] for k in range(model.njnt)}
    groups: dict[int, list[int]] = {}
    for b in range(1, model.nbody):
        groups.setdefault(int(model.body_weldid[b]), []).append(b)
    for weld, members in groups.items():
        p = 0 if weld == 0 else jbody.get(weld)
        if p is None:
            continue
        masses = model.body_mass[members]
        R = [data.ximat[b].reshape(3, 3) for b in members]
        inertias = [r @ np.diag(model.body_inertia[b]) @ r.T for r, b in zip(R, members)]
        mass, com, inertia = _group_inertia(masses, data.xipos[members], inertias)
        world = pdata.oMi[p].act(pmodel.inertias[p])
        label = "fixed to the world" if p == 0 else pmodel.names[p]
        out.compare("group mass [kg]", mass, world.mass, f"{label}, {where}")
        if world.mass > 0.0:
            out.compare("group centre of mass [m]", com, world.lever, f"{label}, {where}")
            out.compare("group inertia [kg m^2]", inertia, world.inertia, f"{label}, {where}")


def mjcf_problems(run_dir: Path, design: dict[str, Any]) -> list[str]:
    """``configurator verify``'s MJCF check of one pareto.json design: its
    ``designs/trial-<n>.xml`` (when written) against its URDF, as problem lines."""
    from .._files import DESIGNS_DIR

    path = Path(run_dir) / DESIGNS_DIR / f"trial-{design['trial']}.xml"
    if not path.is_file():
        return []
    return [f"MJCF {p}" for p in cross_check(path, Path(run_dir) / design["urdf"]).problems]
