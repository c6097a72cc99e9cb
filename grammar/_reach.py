"""How far a catalog's robots can reach: an upper bound from the parts' geometry alone.

The end effector of a derivation sits at the base position moved by a product of rigid
transforms: the base mount's module pose, then per joint the joint origin, the joint's rotation
(about an axis through the origin: no translation), the mount, the attachment's face at its link
length and, between joints, the next module's placement. The translation of a product is a sum
of rotated translations, so its norm is at most the sum of their norms: that sum, maximised over
every production the grammar allows (the longest chain it can build), bounds the distance from
the base position to the end effector at every posture.
"""

from __future__ import annotations

import functools
from typing import Iterable

import numpy as np

from ._catalog import Attachment, Pose
from ._grammar import Grammar


def _norm(pose: Pose, length: float = 0.0) -> float:
    return float(np.linalg.norm(pose.matrix(length)[:3, 3]))


def _face(attachment: Attachment) -> float:
    """Largest |face translation| [m] over the link lengths (convex in the length: an end wins)."""
    lengths = (0.0,) if attachment.length is None else attachment.length
    return max(_norm(attachment.face, v) for v in lengths)


def reach_bound(grammar: Grammar, joints: Iterable[int]) -> float:
    """Upper bound [m] on the distance from the base position to the end effector of any robot
    ``grammar`` derives with one of the joint counts ``joints``, at any posture; -inf when it
    derives none."""
    catalog = grammar.catalog

    @functools.lru_cache(maxsize=None)
    def reach(module_id: str, remaining: int) -> float:
        # From this module's frame: its joint and the ``remaining - 1`` joints after it.
        module = catalog.module(module_id)
        mounts = dict(module.mounts)
        best = -np.inf
        for link in grammar.choices_after(module_id, remaining == 1):
            if remaining == 1:
                end = grammar.end(link)
                step = _norm(mounts[end.mount]) + _face(catalog.attachment(end.attachment))
            else:
                c = grammar.connection(link)
                step = (_norm(mounts[c.mount]) + _face(catalog.attachment(c.attachment)) + _norm(c.placement)
                        + reach(c.next_module, remaining - 1))
            best = max(best, step)
        return _norm(module.joint.origin) + best

    return max((_norm(b.module_pose) + reach(b.module, n) for b in catalog.base_mounts for n in joints),
               default=-np.inf)
