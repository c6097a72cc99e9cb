"""The search space: a grammar derivation and a base position, as Optuna parameters.

Parameter names are shared across joint counts (``link_1`` is joint 1's connection whatever the
number of joints), so one multivariate TPE study with ``group=True`` learns across them:

- ``joints``             the joint count (only when the task explores several);
- ``base``               the base mount; ``base_x``, ``base_y``, ``base_z`` its position [m];
- ``link_<i>``           the attachment on joint ``i`` (``i < N``), and ``way_<i>_<k>`` how it
                         joins: its mount and the next module's placement. Attachments that join
                         in the same ways share ``k``, so TPE learns "a yaw placement" once for
                         every link direction instead of once per (direction, placement) pair;
- ``end``                the attachment (and mount) on the last joint;
- ``length_<i>``         for a continuous attachment on joint ``i``, its length as a fraction
                         of the attachment's range (so one distribution serves all attachments).
"""

from __future__ import annotations

import optuna

from grammar import Derivation, Grammar

from ..evaluation._design import Design
from ..task._task import Task


class DesignSpace:
    """Maps Optuna trials to designs for one task and grammar."""

    def __init__(self, grammar: Grammar, task: Task) -> None:
        self.grammar = grammar
        self.task = task
        self._ends = list(grammar.ends)
        self._bases = list(grammar.bases)
        # Connections grouped by attachment; each group's ways are "<mount>/<placement>" keys.
        self._ways: dict[str, dict[str, str]] = {}
        for c in grammar.catalog.connections:
            self._ways.setdefault(c.attachment, {})[_way(c.id)] = c.id
        self._attachments = list(self._ways)
        signatures: list[tuple[str, ...]] = []
        self._way_set: dict[str, int] = {}
        for attachment, ways in self._ways.items():
            signature = tuple(ways)
            if signature not in signatures:
                signatures.append(signature)
            self._way_set[attachment] = signatures.index(signature)

    def suggest(self, trial: optuna.Trial) -> Design:
        """Draw one design; continuous lengths only for joints whose attachment has one."""
        joints = self.task.joints
        n = joints[0] if len(joints) == 1 else int(trial.suggest_categorical("joints", list(joints)))
        base = self._bases[0] if len(self._bases) == 1 else trial.suggest_categorical("base", self._bases)
        xyz = []
        for axis, (low, high) in zip("xyz", self.task.base_ranges):
            xyz.append(low if low == high else trial.suggest_float(f"base_{axis}", low, high))
        links: list[str] = []
        lengths: list[float | None] = []
        for i in range(1, n + 1):
            if i < n:
                attachment_id = trial.suggest_categorical(f"link_{i}", self._attachments)
                ways = self._ways[attachment_id]
                way = trial.suggest_categorical(f"way_{i}_{self._way_set[attachment_id]}", list(ways))
                link = ways[way]
            else:
                link = trial.suggest_categorical("end", self._ends)
            links.append(link)
            attachment = self.grammar.attachment_of(link)
            if attachment.length is None:
                lengths.append(None)
            else:
                low, high = attachment.length
                lengths.append(low + (high - low) * trial.suggest_float(f"length_{i}", 0.0, 1.0))
        return Design(Derivation(base, tuple(links), tuple(lengths)), (xyz[0], xyz[1], xyz[2]))


def _way(connection_id: str) -> str:
    """How a connection joins, without its attachment: ``<mount>/<placement>`` (or the mount)."""
    parts = connection_id.split("/")
    # A connection entry with one mount and one placement keeps its bare id: it is its own way.
    return "/".join(parts[1:]) if len(parts) == 3 else connection_id
