"""The search space: a grammar derivation and a base position, as Optuna parameters.

Only choices that apply are offered: after a module of type ``m`` the attachments (and ends)
that mount on ``m``. Optuna refuses a changing choice set under one name, so a choice is named by
its context, the type of the module it follows (one name per joint when the catalog has one
module type, as in both shipped catalogs):

- ``joints``              the joint count (only when the task explores several);
- ``base``                the base mount; ``base_x``, ``base_y``, ``base_z`` its position [m];
- ``link_<i>@<m>``        the attachment on joint ``i`` (``i < N``) after module ``m``, and
                          ``way_<i>_<k>`` how it joins: its mount and the next module's placement.
                          Attachments that join in the same ways share ``k``, so TPE learns "a yaw
                          placement" once for every link direction;
- ``end@<m>``             the attachment (and mount) on the last joint, after module ``m``;
- ``length_<i>``          for a continuous attachment on joint ``i``, its length as a fraction
                          of the attachment's range (so one distribution serves all attachments);
- ``torque_weight``       with refinement: the torque pull of the continuous refinement [m^2],
                          log-uniform (:mod:`configurator.kinematics._refine`).

With ``propose_continuous=False`` the base position and lengths are not parameters: they start
at :func:`base_start` and mid-range and the refinement places them.
"""

from __future__ import annotations

import optuna

from grammar import Connection, Derivation, Grammar

from ..evaluation._design import Design
from ..task._task import Task

#: Range of the refinement's torque weight [m^2] (m^2 of squared error per (torque scale)^2).
#: The top end is where a design's trade-off reaches its low-torque end: on Target-1 a yaw-pitch
#: arm refined at 1 still reaches all four targets (12.5 N m), at 1e2-1e3 it drops the high one
#: by 0.2 m for 0.3-0.5 N m. Capped at 1, the default search's fronts had hypervolume ratios
#: 0.83-0.86 there (60 s, seeds 0-2); with 1e3, 0.94-0.97 (lighting 0.88-0.94 -> 0.88-0.95).
TORQUE_WEIGHT = (1e-6, 1e3)


class DesignSpace:
    """Maps Optuna trials to designs for one task and grammar."""

    def __init__(self, grammar: Grammar, task: Task, refine: bool = False, propose_continuous: bool = True) -> None:
        self.grammar = grammar
        self.task = task
        self.refine = refine
        self.propose_continuous = propose_continuous or not refine
        catalog = grammar.catalog
        self._base_start = base_start(task)
        self._bases = list(grammar.bases)
        self._first_module = {b.id: b.module for b in catalog.base_mounts}
        self._several_modules = len(catalog.modules) > 1
        # Per module type: attachment -> {way: connection id}, and the ends, as the grammar derives them.
        self._ways: dict[str, dict[str, dict[str, str]]] = {m.id: {} for m in catalog.modules}
        self._ends = {m: list(grammar.choices_after(m, True)) for m in self._ways}
        for m, attachments in self._ways.items():
            for link in grammar.choices_after(m, False):
                attachments.setdefault(grammar.connection(link).attachment, {})[_way(grammar.connection(link))] = link
        signatures: list[tuple[str, ...]] = []
        self._way_set: dict[tuple[str, str], int] = {}
        for m, attachments in self._ways.items():
            for attachment, ways in attachments.items():
                if tuple(ways) not in signatures:
                    signatures.append(tuple(ways))
                self._way_set[m, attachment] = signatures.index(tuple(ways))

    def _context(self, module: str) -> str:
        return f"@{module}" if self._several_modules else ""

    def suggest(self, trial: optuna.Trial) -> tuple[Design, float | None]:
        """Draw one design (and the refinement's torque weight, None without refinement)."""
        joints = self.task.joints
        n = joints[0] if len(joints) == 1 else int(trial.suggest_categorical("joints", list(joints)))
        base = self._bases[0] if len(self._bases) == 1 else trial.suggest_categorical("base", self._bases)
        xyz = []
        for axis, (low, high), start in zip("xyz", self.task.base_ranges, self._base_start):
            if not self.propose_continuous:
                xyz.append(start)
            elif low == high:
                xyz.append(low)
            else:
                xyz.append(trial.suggest_float(f"base_{axis}", low, high))
        module = self._first_module[base]
        links: list[str] = []
        lengths: list[float | None] = []
        for i in range(1, n + 1):
            context = self._context(module)
            if i < n:
                attachment_id = trial.suggest_categorical(f"link_{i}{context}", list(self._ways[module]))
                ways = self._ways[module][attachment_id]
                way = trial.suggest_categorical(f"way_{i}_{self._way_set[module, attachment_id]}", list(ways))
                link = ways[way]
                module = self.grammar.connection(link).next_module
            else:
                link = trial.suggest_categorical(f"end{context}", self._ends[module])
            links.append(link)
            attachment = self.grammar.attachment_of(link)
            if attachment.length is None:
                lengths.append(None)
            else:
                low, high = attachment.length
                share = trial.suggest_float(f"length_{i}", 0.0, 1.0) if self.propose_continuous else 0.5
                lengths.append(low + (high - low) * share)
        weight = trial.suggest_float("torque_weight", *TORQUE_WEIGHT, log=True) if self.refine else None
        return Design(Derivation(base, tuple(links), tuple(lengths)), (xyz[0], xyz[1], xyz[2])), weight


def base_start(task: Task) -> tuple[float, float, float]:
    """The proposed base [m] when the search leaves it to the refinement: the point of the base
    box nearest the targets' centroid (the refinement also starts from the box centre). The base
    position has local optima (the arm's branches): on lighting, refining one topology from the
    box centre ends at E_x 0.028 m, 8.4 N m, from here at E_x 0, 6.8 N m."""
    centroid = [sum(t.position[k] for t in task.targets) / max(1, len(task.targets)) for k in range(3)]
    return tuple(min(max(c, low), high) for c, (low, high) in zip(centroid, task.base_ranges))  # type: ignore[return-value]


def _way(connection: Connection) -> str:
    """How a connection joins, without its attachment: ``<mount>/<placement>``, read from its
    fields. A connection entry with one mount and one placement has nothing to choose: its id."""
    if connection.id == connection.entry:
        return connection.id
    return f"{connection.mount}/{connection.placement_name}"
