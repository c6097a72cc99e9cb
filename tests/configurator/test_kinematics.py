"""The CasADi kinematics against pinocchio (via the exported URDF and via a model built from the
chain) and against SerialChain's numpy reference; the compile cache."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import grammar
from configurator.kinematics import _kinematics as kin

TOL = 1e-9
CATALOGS = {name: grammar.Grammar(grammar.load_catalog(grammar.resolve_catalog_path(name)))
            for name in ("general", "actuator_module")}


def _random_case(catalog: str, joints: int, seed: int, payload: float):
    rng = np.random.default_rng(seed)
    g = CATALOGS[catalog]
    assembly = grammar.derive(g, g.random(rng, joints), tuple(rng.uniform(-1.0, 1.0, 3)))
    chain = assembly.chain().with_payload(payload)
    q = rng.uniform(chain.lower, chain.upper)
    return assembly, chain, q


cases = st.tuples(st.sampled_from(sorted(CATALOGS)), st.integers(1, 6), st.integers(0, 2**31 - 1),
                  st.sampled_from([0.0, 0.35, 2.0]))


def _pin_from_chain(chain: grammar.SerialChain) -> tuple[pin.Model, int]:
    """A pinocchio model built joint by joint from the chain's numbers (no URDF involved)."""
    model = pin.Model()
    parent = 0
    for i, joint in enumerate(chain.joints, start=1):
        T = joint.T_parent_joint if i > 1 else chain.T_world_base @ joint.T_parent_joint
        parent = model.addJoint(parent, pin.JointModelRevoluteUnaligned(*joint.axis), pin.SE3(T[:3, :3], T[:3, 3]),
                                joint.name)
        for body in chain.bodies:
            if body.joint == i:
                inertia = pin.Inertia(body.mass, body.com, body.inertia)
                model.appendBodyToJoint(parent, inertia, pin.SE3(body.T_joint_body[:3, :3], body.T_joint_body[:3, 3]))
    ee = chain.T_joint_ee
    frame = model.addFrame(pin.Frame("end_effector", parent, 0, pin.SE3(ee[:3, :3], ee[:3, 3]), pin.FrameType.OP_FRAME))
    return model, frame


def _pin_values(model: pin.Model, frame: int, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[frame].homogeneous, pin.computeGeneralizedGravity(model, data, q)


@settings(max_examples=60, deadline=None)
@given(cases)
def test_fk_and_gravity_match_pinocchio_urdf(case):
    """CasADi FK (frame end_effector) and gravity torque equal pinocchio's on the exported URDF."""
    catalog, joints, seed, payload = case
    assembly, chain, q = _random_case(catalog, joints, seed, payload)
    model = pin.buildModelFromXML(grammar.urdf_string(assembly, payload))
    assert model.nq == chain.dof
    assert [model.names[i] for i in range(1, model.njoints)] == [j.name for j in chain.joints]
    T_pin, tau_pin = _pin_values(model, model.getFrameId("end_effector"), q)
    T, tau = kin.forward(chain, q)
    np.testing.assert_allclose(T, T_pin, atol=TOL, rtol=0)
    np.testing.assert_allclose(tau, tau_pin, atol=TOL, rtol=0)


@settings(max_examples=60, deadline=None)
@given(cases)
def test_fk_and_gravity_match_pinocchio_model_and_numpy(case):
    """The same against a pinocchio model built from the chain, and SerialChain's numpy code."""
    catalog, joints, seed, payload = case
    _, chain, q = _random_case(catalog, joints, seed, payload)
    T, tau = kin.forward(chain, q)
    np.testing.assert_allclose(T, chain.T_world_ee(q), atol=TOL, rtol=0)
    np.testing.assert_allclose(tau, chain.gravity_torque(q), atol=TOL, rtol=0)
    T_pin, tau_pin = _pin_values(*_pin_from_chain(chain), q)
    np.testing.assert_allclose(T, T_pin, atol=TOL, rtol=0)
    np.testing.assert_allclose(tau, tau_pin, atol=TOL, rtol=0)


@settings(max_examples=20, deadline=None)
@given(cases)
def test_analytic_gravity_jacobian_matches_ad(case):
    catalog, joints, seed, payload = case
    _, chain, q = _random_case(catalog, joints, seed, payload)
    qs, ps = ca.SX.sym("q", chain.dof), ca.SX.sym("p", kin.param_size(chain.dof))
    e = kin.chain_expr(qs, ps)
    f = ca.Function("f", [qs, ps], [kin.gravity_jacobian(e), ca.jacobian(e.tau, qs)])
    analytic, ad = (np.array(v) for v in f(q, kin.pack(chain)))
    np.testing.assert_allclose(analytic, ad, atol=TOL, rtol=0)


def test_one_function_serves_every_assembly_of_a_joint_count():
    """Built once: the same CasADi function object for different assemblies and payloads."""
    _, a, _ = _random_case("general", 3, 1, 0.0)
    _, b, _ = _random_case("actuator_module", 3, 2, 1.0)
    assert kin.kinematics_function(3) is kin.kinematics_function(3)
    assert kin.pack(a).shape == kin.pack(b).shape == (kin.param_size(3),)


_CHILD = """
import numpy as np, grammar
from configurator import solve_ik, Target
g = grammar.Grammar(grammar.load_catalog(grammar.resolve_catalog_path("general")))
chain = grammar.derive(g, g.random(np.random.default_rng(0), 1)).chain()
x = chain.T_world_ee(np.array([0.3]))[:3, 3]
print(float(solve_ik(chain, [Target(x)]).position_error[0]))
"""


def test_compile_cache_is_safe_for_processes_starting_at_once(tmp_path: Path):
    """Two processes build the same libraries at the same time into an empty cache: both work,
    one library per function is left, no temporary files remain."""
    env = {**os.environ, "CONFIGURATOR_CACHE": str(tmp_path), "CONFIGURATOR_JIT": "1",
           "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    procs = [subprocess.Popen([sys.executable, "-c", _CHILD], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    for p in procs:
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        assert float(out) < 1e-9
        assert "failed" not in err
    folder = tmp_path / "casadi"
    libraries = sorted(f.name for f in folder.iterdir() if f.suffix == ".so")
    stems = [n.split("-")[0] for n in libraries]
    assert any(n.startswith("ik_plain_pos_1_") for n in stems) and len(stems) == len(set(stems))
    assert not [f for f in folder.iterdir() if f.name.startswith(".build-")]


_CHILD_VALUES = """
import numpy as np, grammar
from configurator import solve_ik, Target
g = grammar.Grammar(grammar.load_catalog(grammar.resolve_catalog_path("actuator_module")))
chain = grammar.derive(g, g.random(np.random.default_rng(4), 4)).chain().with_payload(0.4)
x = [chain.T_world_ee(q)[:3, 3] for q in np.random.default_rng(5).uniform(chain.lower, chain.upper, (3, 4))]
sol = solve_ik(chain, [Target(p) for p in x])
values = np.concatenate([sol.q.ravel(), sol.tau.ravel()]).tolist()
"""


@pytest.mark.parametrize("jit", ["0", "1"])
def test_compiled_and_uncompiled_functions_give_the_same_numbers(jit: str):
    """CONFIGURATOR_JIT=0 (CasADi's virtual machine, no compiler) and the compiled library agree."""
    env = {**os.environ, "CONFIGURATOR_JIT": jit, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    code = _CHILD_VALUES + "print(repr(values))\n"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    here: dict = {}
    exec(_CHILD_VALUES, here)  # the same computation in this process (compiled)
    np.testing.assert_allclose(eval(out.stdout), here["values"], atol=1e-10)


@pytest.fixture
def fresh_compiled(monkeypatch: pytest.MonkeyPatch, tmp_path: Path):
    """The compiled functions of this process forgotten (also afterwards, so that nothing built
    under a patched constant outlives the test), the disk cache in ``tmp_path``, the JIT on."""
    from configurator.kinematics import _compile, _ik, _lm, _refine

    def forget() -> None:
        _compile._loaded.clear()
        _ik._calls.clear()
        _lm.solver_function.cache_clear()
        _refine._target_function.cache_clear()
        _refine._mapped.cache_clear()

    monkeypatch.setenv("CONFIGURATOR_CACHE", str(tmp_path))
    monkeypatch.delenv("CONFIGURATOR_JIT", raising=False)
    forget()
    yield forget
    monkeypatch.undo()
    forget()


def test_a_constant_baked_into_the_compiled_code_selects_another_library(fresh_compiled, monkeypatch, tmp_path):
    """The cache key is the generated C: gravity doubled (a number the expressions bake in, read
    from grammar) compiles new libraries whose torques are doubled; unchanged, the cached ones load."""
    from configurator import Target, solve_ik
    from configurator.kinematics._ik import IKOptions

    _, chain, _ = _random_case("actuator_module", 3, 3, 0.5)
    q = np.random.default_rng(6).uniform(chain.lower, chain.upper, (4, 3))
    targets = [Target(chain.T_world_ee(p)[:3, 3]) for p in q]
    plain = IKOptions(torque_weight=0.0)  # postures by accuracy alone: the same at any gravity

    def libraries() -> set[str]:
        return {f.name for f in (tmp_path / "casadi").iterdir() if f.suffix == ".so"}

    first = solve_ik(chain, targets, plain)
    built = libraries()
    assert built and all(n.startswith("ik_plain_pos_3_") for n in built)
    np.testing.assert_allclose(first.tau, [chain.gravity_torque(p) for p in first.q], atol=1e-9)
    fresh_compiled()
    again = solve_ik(chain, targets, plain)
    assert libraries() == built  # same code, same key: loaded from the cache, nothing compiled
    np.testing.assert_array_equal(again.tau, first.tau)

    fresh_compiled()
    monkeypatch.setattr(kin, "GRAVITY", 2.0 * np.asarray(grammar.GRAVITY))
    doubled = solve_ik(chain, targets, plain)
    new = libraries() - built
    assert {n.split("-")[0] for n in new} == {n.split("-")[0] for n in built}  # same functions, new keys
    np.testing.assert_allclose(doubled.q, first.q, atol=1e-12)
    np.testing.assert_allclose(doubled.tau, 2.0 * first.tau, rtol=1e-9, atol=1e-9)
    assert np.abs(first.tau).max() > 0.1
