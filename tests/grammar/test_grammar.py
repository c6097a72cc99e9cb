"""Productions, counting and derivation: counts against brute-force enumeration."""

from __future__ import annotations

import numpy as np
import pytest

from grammar import Derivation, DerivationError, Grammar, derive, load_catalog, resolve_catalog_path


@pytest.fixture(scope="module")
def actuator() -> Grammar:
    return Grammar(load_catalog(resolve_catalog_path("actuator_module")))


@pytest.fixture(scope="module")
def general() -> Grammar:
    return Grammar(load_catalog(resolve_catalog_path("general")))


@pytest.mark.parametrize("joints", [1, 2])
def test_count_equals_enumeration(actuator: Grammar, joints: int) -> None:
    derivations = list(actuator.enumerate(joints))
    assert len(derivations) == actuator.count(joints)
    assert len({d.key() for d in derivations}) == len(derivations)


def test_counts_follow_the_productions(actuator: Grammar) -> None:
    bases, conns, ends = len(actuator.bases), len(actuator.connections), len(actuator.ends)
    for n in range(1, 5):
        assert actuator.count(n) == bases * conns ** (n - 1) * ends


def test_general_enumeration_takes_given_lengths(general: Grammar) -> None:
    derivations = list(general.enumerate(1, lengths=[0.1, 0.6]))
    assert len(derivations) == general.count(1) * 2
    with pytest.raises(DerivationError, match="continuous"):
        next(general.enumerate(1))


def test_random_derivations_are_valid_and_seeded(actuator: Grammar, general: Grammar) -> None:
    for g in (actuator, general):
        a = [g.random(np.random.default_rng(7), 4) for _ in range(2)]
        assert a[0] == a[1]
        g.check(a[0])


def test_assembly_graph_and_chain(actuator: Grammar) -> None:
    d = Derivation("upright", ("attachment_1/shaft_a/r0", "attachment_2_straight_60@both_ends"), (None, None))
    assembly = derive(actuator, d, (0.1, -0.2, 0.3))
    assert assembly.parts == ["base", "module_1", "attachment_1", "module_2", "attachment_2"]
    chain = assembly.chain()
    assert [j.name for j in chain.joints] == ["joint_1", "joint_2"]
    # Joint 1 axis is horizontal on the upright mount; joint 1 sits 0.01 + 0.08 m above the base.
    T = chain.joint_frames(np.zeros(2))
    assert T[1][:3, 3] == pytest.approx([0.1, -0.2, 0.3 + 0.09])
    assert T[1][:3, :3] @ chain.joints[0].axis == pytest.approx([0, 1, 0])
    # Module 2 stands on Attachment 1 (8 mm) on shaft end a (0.035 m out): its joint 0.08 m further.
    assert T[2][:3, 3] == pytest.approx([0.1, -0.2 + 0.035 + 0.008 + 0.08, 0.39])
    mass = 0.45 * 2 + sum(chain.bodies[i].mass for i in (2, 4))
    assert chain.total_mass == pytest.approx(mass + chain.bodies[0].mass)


@pytest.mark.parametrize(
    "derivation, message",
    [
        (Derivation("nope", ("attachment_1@shaft_a",), (None,)), "base must be one of upright, side"),
        (Derivation("upright", ("attachment_1/shaft_a/r0",), (None,)), "joint 1: end must be one of"),
        (Derivation("upright", ("attachment_1@shaft_a", "attachment_1@shaft_a"), (None, None)), "joint 1: connection must be one of"),
        (Derivation("upright", ("attachment_1@shaft_a",), (0.2,)), "fixed length"),
        (Derivation("upright", ("attachment_1@shaft_a",), ()), "one length per joint"),
    ],
)
def test_invalid_derivations_list_the_valid_choices(actuator: Grammar, derivation: Derivation, message: str) -> None:
    with pytest.raises(DerivationError, match=message):
        derive(actuator, derivation)


def test_general_length_out_of_range(general: Grammar) -> None:
    d = Derivation("axis_z0", ("link_px@origin",), (0.7,))
    with pytest.raises(DerivationError, match=r"length must be in \[0.1, 0.6\] m"):
        derive(general, d)
