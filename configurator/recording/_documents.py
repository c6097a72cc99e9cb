"""The recording's markdown: each candidate's summary and the run summary."""

from __future__ import annotations

from typing import Sequence

from ..evaluation._evaluate import REACHED as REACHED_TOLERANCE
from ..objectives._registry import MEASURES, Measure
from ..results._recommend import rule, targets_reached
from ..results._records import TrialRecord
from ..task._task import Task
from ..results._recommend import reaches_every_target
from ._front import opening_design
from ._scene import PARETO_TIMELINE, TIMELINE

#: The opening design's rule: the recommendation's (``results._recommend.rule``), for the paper's two.
OPENING_RULE = rule()


def _extra(record: TrialRecord) -> list[Measure]:
    """The task's objectives beyond the paper's two (and joints, which every table shows)."""
    return [MEASURES[n] for n in record.objectives if n not in ("position_error", "torque", "joints")]


def candidate_summary(record: TrialRecord, place: int | None, front_size: int) -> str:
    """The markdown head of a trial's document: what it is and how it scored, or why not; and
    its place on the final front (``place`` 1-based in E_x order, None when not on it)."""
    design, result, feasible = record.design, record.result, record.feasible
    lines = [f"## Trial {record.number}", ""]
    if design is None or result is None:
        return "\n".join(lines + [f"No design recorded (trial {record.state.lower()})."])
    if place is not None:
        lines += [f"- **on the final front: place {place} of {front_size}** in E_x order (`{PARETO_TIMELINE}` step {place})"]
    else:
        lines += ["- not on the final front"]
    base = ", ".join(f"{v:.3f}" for v in design.base_xyz)
    lines += [f"- joints: {design.joints}", f"- base at ({base}) m"]
    if not result.ok:
        lines += [f"- **failed**: {result.reason}"]
    elif result.violation > 0.0 and result.overlaps:
        pairs = "; ".join(f"{a} / {b} ({1000 * d:.1f} mm)" for a, b, d in result.overlaps)
        lines += [f"- **rejected, parts overlap** ({1000 * result.violation:.1f} mm beyond the allowance): {pairs}",
                  "- shown in the zero posture, the overlapping parts in red"]
    elif result.violation > 0.0:
        # Free at the zero posture; at some target no posture the IK found is collision-free.
        hit = [(k, t) for k, t in enumerate(result.targets, start=1) if t.collisions]
        where = "; ".join(f"target {k}: " + ", ".join(f"{a} / {b} ({1000 * d:.1f} mm)" for a, b, d in t.collisions)
                          for k, t in hit)
        lines += [f"- **rejected, parts collide at a target posture** ({1000 * result.violation:.1f} mm beyond "
                  f"the allowance): {where}", "- shown at each target posture, the colliding parts in red"]
    else:
        reached = targets_reached(record)
        lines += [f"- E_x = {result.e_x:.4f} m ({reached} of {len(result.targets)} targets within "
                  f"{1000 * REACHED_TOLERANCE:g} mm)",
                  f"- E_tau = {result.e_tau:.3f} N m"]
        lines += [f"- {m.label} = {record.value(m.name):.4g}{' ' + m.unit if m.unit else ''}" for m in _extra(record)]
        if result.rating_excess > 0.0:
            lines += [f"- above a module's rated torque by {result.rating_excess:.2f} N m"]
        if not feasible:
            lines += ["- not on the front: outside the modules' ratings, which this task requires"]
    return "\n".join(lines)


def run_summary(task: Task, rows: Sequence[TrialRecord], front: Sequence[TrialRecord]) -> str:
    """The run: the task, how the recording is organised, the opening design and the final front."""
    feasible = sum(1 for r in rows if r.feasible)
    lo, hi = zip(*task.base_ranges)
    lines = [
        f"# {task.name}", "",
        f"- {len(task.targets)} targets, payload {task.payload:g} kg, joints {', '.join(map(str, task.joints))}",
        f"- base within ({', '.join(f'{v:g}' for v in lo)}) .. ({', '.join(f'{v:g}' for v in hi)}) m",
        f"- {len(rows)} trials, {feasible} feasible, {len(front)} designs on the final front", "",
        f"Timelines: `{PARETO_TIMELINE}` steps 1..{len(front)} are the final front in order of E_x and step "
        f"{len(front) + 1} the opening design, where the viewer comes to rest; `{TIMELINE}` is every candidate in "
        "the order the search tried them. One tab per target posture on the left.", "",
    ]
    opening = opening_design(front)
    if opening is None:
        return "\n".join(lines + ["No feasible design: nothing on the front."])
    extra = _extra(opening)
    lines += [f"## Opens on trial {opening.number}, the recommended design", "",
              f"Rule (pareto.json `recommended`, the summary of `configurator solve`): {rule(opening.objectives)}.", "",
              "## Final front", "",
              "| place | trial | joints | E_x [m] | E_tau [N m] | " + "".join(f"{m.heading} | " for m in extra)
              + "every target reached |",
              "|---:|---:|---:|---:|---:|" + "---:|" * len(extra) + ":---:|"]
    for k, r in enumerate(front, start=1):
        mark = "**" if r is opening else ""
        values = "".join(f"{r.value(m.name):.4g} | " for m in extra)
        lines.append(f"| {k} | {mark}{r.number}{mark} | {r.joints} | {r.result.e_x:.4g} | {r.result.e_tau:.4g} | "
                     f"{values}{'yes' if reaches_every_target(r) else 'no'} |")
    return "\n".join(lines)
