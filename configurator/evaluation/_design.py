"""A candidate design: a grammar derivation and where the base stands."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from grammar import Derivation


@dataclass(frozen=True)
class Design:
    """One candidate: the choices and where the base stands.

    Attributes:
        derivation: the grammar derivation.
        base_xyz: base position in the world [m].
    """

    derivation: Derivation
    base_xyz: tuple[float, float, float]

    @property
    def joints(self) -> int:
        return self.derivation.joints

    def key(self) -> str:
        """Identity for "already evaluated": the derivation and the base to 0.1 mm."""
        return json.dumps([self.derivation.key(), [round(v, 4) for v in self.base_xyz]])

    def to_json(self) -> dict[str, Any]:
        d = self.derivation
        return {"base": d.base, "links": list(d.links), "lengths": list(d.lengths), "base_xyz": list(self.base_xyz)}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> "Design":
        derivation = Derivation(data["base"], tuple(data["links"]), tuple(data["lengths"]))
        return cls(derivation, tuple(float(v) for v in data["base_xyz"]))
