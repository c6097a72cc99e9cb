"""Reproduce the paper's five experiments on the example tasks and check what it found.

Runs the searches of ``EXPERIMENTS`` (each prints its task, joint counts, budget and seed),
saves one figure per experiment under ``docs/`` (the Pareto front of each joint count with the
two designs discussed marked, and those designs drawn at every target), and prints a table:
each finding of the paper, whether it holds here, and the numbers behind it.

Definitions (the paper gives none):

- E_x ~ 0: every target reached within ``X_TOL`` = 1 cm (the paper's "almost zero" on plots
  that span metres; a tenth of the 0.15 m link thickness). The IK reaches a reachable target to
  about 1e-5 m; what stays is the search's precision on continuous lengths and base heights, and
  a SCARA's height is set by those alone (E_x = 5 x its height error on Target-3). How many
  designs are within 1 mm is printed beside it;
- E_tau ~ 0: E_tau < ``TAU_TOL`` = 1e-6 N m;
- a joint is ``yaw`` when its axis is vertical at the zero posture, ``pitch`` when horizontal
  (``grammar.joint_kind``), and ``idle`` as well when in every posture
  the end effector and the mass it carries lie on its axis (it changes neither objective);
- "the 4-joint front is no better than the 3-joint one": the least E_tau among 4-joint designs
  with E_x ~ 0 is at least ``(1 - NO_BETTER_TOL)`` = 90 % of the 3-joint one's (the hypervolume
  of both fronts against a common reference point is printed beside it);
- "root joints of low-torque designs are yaw": at least ``ROOT_YAW_SHARE`` = 90 % of the front
  designs whose E_tau is at most the median of their front (each experiment and joint count);
- the two designs discussed per joint count: (1) the most accurate one, the least E_tau among
  those with E_x ~ 0 or, when none reaches every target, the least E_x; (2) the least-torque
  end of the front. For the actuator-module tasks, (1) is "the chosen design".

One Optuna study per joint count (the paper's protocol): one study shared by 2, 3 and 4 joints
splits its budget unevenly and, on Target-1 at 1500 trials, found no 3-joint design with
E_x ~ 0. ``REFERENCE_DESIGNS`` are evaluated directly, without a search, to show what exists
where a search falls short. Runs go to ``runs/paper/`` (``--out``; each run folder also gets what
``configurator solve`` writes), emptied first unless ``--reuse`` reads the studies already
there. ``--sampler`` swaps the default search for another of the task samplers (``cf.SAMPLERS``).
docs/experiments.md shows the results. Run from the repository root:

    .venv/bin/python benchmarks/paper.py [--only general_target3] [--trials N] [--seed S]
        [--sampler tpe|tpe-plain|nsga2|random] [--out runs/paper] [--docs docs] [--reuse] [--no-plots]

The comparison run of docs/experiments.md:

    .venv/bin/python benchmarks/paper.py --sampler nsga2 --trials 4000 --out runs/paper-nsga2 --docs docs/nsga2
"""

from __future__ import annotations

import argparse
import io
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import configurator as cf  # noqa: E402
from configurator import Design, Task, TrialRecord, build, evaluate_design, hypervolume, load_task, non_dominated  # noqa: E402
from grammar import Grammar, joint_kind  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
X_TOL = 1e-2  #: [m] per target: "E_x ~ 0" when every target is within it
FINE_TOL = 1e-3  #: [m] per target: the IK's success criterion, reported beside X_TOL
TAU_TOL = 1e-6  #: [N m]: "E_tau ~ 0" below it
NO_BETTER_TOL = 0.10  #: 4 joints "no better" when they save less than this share of the torque
SLIGHTLY = 0.1  #: [m] Target-2: "slightly lower accuracy" is E_x up to this (2 cm a target)
ROOT_YAW_SHARE = 0.9  #: "root joints of low-torque designs are yaw": at least this share of them


# ------------------------------------------------------------------------------ experiments


@dataclass(frozen=True)
class Experiment:
    """One of the paper's experiments: a task file, its joint counts, a budget per study."""

    key: str
    title: str
    joints: tuple[int, ...]
    trials: int  #: per joint count (one study each)
    seed: int = 0

    @property
    def task_path(self) -> Path:
        return ROOT / "examples" / f"{self.key}.toml"


EXPERIMENTS = (
    Experiment("general_target1", "General configuration, Target-1 (paper Fig. 5)", (2, 3, 4), 1000),
    Experiment("general_target2", "General configuration, Target-2 (paper Fig. 6)", (3,), 1000),
    Experiment("general_target3", "General configuration, Target-3 (paper Fig. 7)", (3, 4), 1000),
    Experiment("monitor", "Actuator modules, monitor task (paper Fig. 9)", (3,), 1000),
    Experiment("lighting", "Actuator modules, lighting task (paper Fig. 10)", (3,), 1000),
)


#: Designs evaluated directly, not searched: they show what exists when a search misses it.
#: (task key, what it shows, design as in pareto.json)
REFERENCE_DESIGNS = (
    ("general_target1", ("4 joints reach every target with zero torque: three yaw joints place the last (pitch)"
                         " joint, whose 0.25 m link hangs down at the three low targets and stands up at the high one"),
     {"base": "axis_z0", "links": ["link_nx/origin/axis_z0", "link_pz/origin/axis_z180", "link_ny/origin/axis_x90",
                                   "link_nx@origin"], "lengths": [0.59, 0.59, 0.46, 0.25], "base_xyz": [0.60, 0.70, 0.06]}),
    ("general_target1", ("3 joints: the least torque at E_x ~ 0 we found (a single-objective TPE search, 1500"
                         " trials, over yaw roots with a pitch last joint)"),
     {"base": "axis_z0", "links": ["link_py/origin/axis_z180", "link_pz/origin/axis_y90", "link_py@origin"],
      "lengths": [0.5518, 0.5912, 0.2823], "base_xyz": [0.0070, 0.0077, 0.0682]}),
    ("general_target3", "a 4-joint SCARA built by hand: a 0.5 m column, then three 0.6 m links, all joints yaw",
     {"base": "axis_z0", "links": ["link_pz/origin/axis_z0", "link_px/origin/axis_z90", "link_px/origin/axis_z0",
                                   "link_px@origin"], "lengths": [0.5, 0.6, 0.6, 0.6], "base_xyz": [0.0, 0.0, 0.0]}),
)


# ------------------------------------------------------------------------------ designs


@dataclass
class Described:
    """A design as the findings and the docs read it."""

    record: TrialRecord
    kinds: list[str]  #: yaw / pitch / tilted per joint, axis at the zero posture
    idle: list[bool]  #: per joint: it turns nothing that matters (see _idle)
    links: list[str]  #: per joint: "0.42 m" (general) or the attachment (actuator module)
    lengths: list[float | None]
    chain: Any

    @property
    def number(self) -> int:
        return self.record.number

    @property
    def e_x(self) -> float:
        return self.record.result.e_x

    @property
    def e_tau(self) -> float:
        return self.record.result.e_tau

    @property
    def max_error(self) -> float:
        return max_error(self.record)

    @property
    def layout(self) -> str:
        return "-".join(k + (" (idle)" if i else "") for k, i in zip(self.kinds, self.idle))

    @property
    def pitch_carried(self) -> float:
        """[m] Link length from the first working pitch joint on: the links whose weight a pitch
        joint holds (general configuration)."""
        first = next((i for i, (k, idle) in enumerate(zip(self.kinds, self.idle)) if k != "yaw" and not idle), None)
        return 0.0 if first is None else float(sum(v or 0.0 for v in self.lengths[first:]))

    @property
    def working_yaw_only(self) -> bool:
        """Every joint that moves anything is a yaw joint (and at least one does)."""
        working = [k for k, i in zip(self.kinds, self.idle) if not i]
        return bool(working) and all(k == "yaw" for k in working)

    def line(self) -> str:
        base = ", ".join(f"{v:+.2f}" for v in self.record.design.base_xyz)
        joints = "; ".join(f"J{i + 1} {k}{' (idle)' if idle else ''} / {l}"
                           for i, (k, idle, l) in enumerate(zip(self.kinds, self.idle, self.links)))
        name = f"trial {self.number}" if self.number >= 0 else "design"
        return (f"{name}: E_x {self.e_x:.4f} m (worst target {1000 * self.max_error:.1f} mm), "
                f"E_tau {self.e_tau:.3f} N m; base ({base}) m, mount {self.record.design.derivation.base}; {joints}")


def max_error(record: TrialRecord) -> float:
    return max((t.error for t in record.result.targets), default=float("inf"))


def reaches(record: TrialRecord) -> bool:
    """E_x ~ 0: every target within X_TOL."""
    return max_error(record) < X_TOL


def short_attachment(ident: str) -> str:
    return ident.replace("attachment_2_", "A2 ").replace("attachment_1", "A1").replace("_", " ") + (" mm" if ident.startswith("attachment_2") else "")


def describe(grammar: Grammar, record: TrialRecord) -> Described:
    chain = build(grammar, record.design).chain()
    frames = chain.joint_frames(np.zeros(chain.dof))
    kinds, idle = [], []
    for i, joint in enumerate(chain.joints):
        axis = frames[i + 1][:3, :3] @ joint.axis
        kinds.append(joint_kind(axis))
        idle.append(_idle(chain, i + 1))
    links, lengths = [], []
    for link, length in zip(record.design.derivation.links, record.design.derivation.lengths):
        attachment = grammar.attachment_of(link)
        lengths.append(length)
        if length is not None:
            links.append(f"{length:.2f} m along {attachment.id.removeprefix('link_')}")
        else:
            links.append(short_attachment(attachment.id))
    return Described(record, kinds, idle, links, lengths, chain.with_payload(0.0))


def _idle(chain: Any, j: int) -> bool:
    """Joint ``j`` (1-based) turns nothing that matters: in every posture the end effector and
    the mass centre of every body it carries lie on its axis (e.g. the last link along its own
    joint axis), so neither E_x nor E_tau depends on it. Checked at the zero posture and at a
    few random ones within the limits."""
    rng = np.random.default_rng(0)
    postures = [np.zeros(chain.dof)] + [rng.uniform(chain.lower, chain.upper) for _ in range(4)]
    for q in postures:
        frames = chain.joint_frames(q)
        origin, axis = frames[j][:3, 3], frames[j][:3, :3] @ chain.joints[j - 1].axis
        points = [chain.T_world_ee(q)[:3, 3]]
        for body in chain.bodies:
            if body.joint >= j and body.mass > 0.0:
                T = frames[body.joint] @ body.T_joint_body
                points.append(T[:3, :3] @ body.com + T[:3, 3])
        if any(np.linalg.norm(np.cross(axis, p - origin)) > 1e-9 for p in points):
            return False
    return True


def front(rows: list[TrialRecord]) -> list[TrialRecord]:
    """Feasible non-dominated designs of one joint count, by E_x (first trial of each design)."""
    feasible, seen = [], set()
    for r in rows:
        if r.feasible and r.design.key() not in seen:
            seen.add(r.design.key())
            feasible.append(r)
    chosen = [feasible[i] for i in non_dominated([(r.result.e_x, r.result.e_tau) for r in feasible])]
    return sorted(chosen, key=lambda r: (r.result.e_x, r.result.e_tau))


def most_accurate(rows: list[TrialRecord]) -> TrialRecord | None:
    """The least E_tau among feasible designs with E_x ~ 0, else the least E_x."""
    feasible = [r for r in rows if r.feasible]
    if not feasible:
        return None
    exact = [r for r in feasible if reaches(r)]
    if exact:
        return min(exact, key=lambda r: (r.result.e_tau, r.result.e_x))
    return min(feasible, key=lambda r: (r.result.e_x, r.result.e_tau))


def least_torque(rows: list[TrialRecord]) -> TrialRecord | None:
    feasible = [r for r in rows if r.feasible]
    return min(feasible, key=lambda r: (r.result.e_tau, r.result.e_x)) if feasible else None


# ------------------------------------------------------------------------------ running


@dataclass
class Outcome:
    """The searches of one experiment."""

    experiment: Experiment
    task: Task
    grammar: Grammar
    rows: dict[int, list[TrialRecord]]  #: joint count -> finished trials
    wall: dict[int, float]  #: joint count -> search wall time [s]
    picks: dict[int, list[Described]] = field(default_factory=dict)  #: (1), (2) per joint count

    def feasible(self, n: int) -> list[TrialRecord]:
        return [r for r in self.rows[n] if r.feasible]


def run_experiment(exp: Experiment, out: Path, reuse: bool, say: Callable[[str], None], sampler: str = "tpe",
                   outputs: bool = True) -> Outcome:
    """Run (or with ``reuse`` read back) one study per joint count of ``exp`` under ``out``;
    with ``outputs`` each run folder also gets the files of ``configurator solve``."""
    base_task = load_task(exp.task_path)
    grammar = Grammar(base_task.catalog)
    rows, wall = {}, {}
    for n in exp.joints:
        task = replace(base_task, name=f"{base_task.name}_n{n}")
        run_dir = out / exp.key / f"joints_{n}"
        if reuse and run_dir.exists():
            run = cf.open_run(run_dir, task)  # the folder's task copy keeps the file's name, not the per-count one
            wall[n] = float("nan")
        else:
            shutil.rmtree(run_dir, ignore_errors=True)
            started = time.perf_counter()
            run = cf.solve(task, trials=exp.trials, seed=exp.seed, joints=[n], sampler=sampler, out=run_dir,
                           write=outputs, recording=False)
            wall[n] = time.perf_counter() - started
        rows[n] = run.trials()
        feasible = sum(r.feasible for r in rows[n])
        timing = "reused" if np.isnan(wall[n]) else f"{wall[n]:.1f} s"
        say(f"  {exp.key}: {n} joints, {len(rows[n])} trials (seed {exp.seed}), {feasible} feasible, {timing}")
    outcome = Outcome(exp, base_task, grammar, rows, wall)
    for n in exp.joints:
        picks = []
        for pick in (most_accurate(rows[n]), least_torque(rows[n])):
            if pick is not None and all(p.number != pick.number for p in picks):
                picks.append(describe(grammar, pick))
        outcome.picks[n] = picks
    return outcome


# ------------------------------------------------------------------------------ findings


@dataclass
class Finding:
    experiment: str
    claim: str
    holds: bool
    numbers: str
    paper: str = ""


def general_target1(o: Outcome) -> list[Finding]:
    g = o.grammar
    out = []
    n2 = o.feasible(2)
    best2 = min(n2, key=lambda r: r.result.e_x)
    out.append(Finding(o.experiment.key, "2 joints: E_x > 0 on the whole front (no design reaches all 4 targets)",
                       not any(reaches(r) for r in n2),
                       f"least E_x {best2.result.e_x:.3f} m (trial {best2.number}, E_tau {best2.result.e_tau:.1f} N m)",
                       "E_x 0.275 m"))
    zero = least_torque(n2)
    d = describe(g, zero)
    out.append(Finding(o.experiment.key, "2 joints: the zero-torque end of the front uses only yaw joints",
                       zero.result.e_tau < TAU_TOL and d.working_yaw_only,
                       f"trial {zero.number}: E_tau {zero.result.e_tau:.2g} N m, E_x {zero.result.e_x:.3f} m, {d.layout}",
                       "E_x 0.882 m, yaw-yaw"))
    exact3 = [r for r in o.feasible(3) if reaches(r)]
    fine3 = [r for r in exact3 if max_error(r) < FINE_TOL]
    best3 = most_accurate(o.rows[3])
    out.append(Finding(o.experiment.key, "3 joints reach E_x ~ 0", bool(exact3),
                       f"{len(exact3)} designs ({len(fine3)} within 1 mm); least E_tau among them {best3.result.e_tau:.1f} N m"
                       f" (trial {best3.number}, {describe(g, best3).layout})" if exact3 else f"least E_x {best3.result.e_x:.3f} m",
                       "E_x = 0"))
    out.append(no_better(o, 3, 4))
    return out


def no_better(o: Outcome, fewer: int, more: int) -> Finding:
    """More joints no better: least E_tau at E_x ~ 0 within NO_BETTER_TOL; hypervolumes beside it."""
    best = {n: [r for r in o.feasible(n) if reaches(r)] for n in (fewer, more)}
    tau = {n: min((r.result.e_tau for r in best[n]), default=float("inf")) for n in (fewer, more)}
    fronts = {n: [(r.result.e_x, r.result.e_tau) for r in front(o.rows[n])] for n in (fewer, more)}
    union = fronts[fewer] + fronts[more]
    ref = (1.1 * max(p[0] for p in union), 1.1 * max(p[1] for p in union))
    hv = {n: hypervolume(fronts[n], ref) for n in (fewer, more)}
    holds = np.isfinite(tau[fewer]) and tau[more] >= (1.0 - NO_BETTER_TOL) * tau[fewer]
    ratio = tau[more] / tau[fewer] if np.isfinite(tau[fewer]) and tau[fewer] > 0 else float("nan")
    numbers = (f"least E_tau at E_x ~ 0: {fewer} joints {tau[fewer]:.1f} N m, {more} joints {tau[more]:.1f} N m"
               f" (ratio {ratio:.2f}, holds if >= {1 - NO_BETTER_TOL:.2f}); hypervolume, reference"
               f" ({ref[0]:.2f} m, {ref[1]:.0f} N m): {hv[fewer]:.1f} vs {hv[more]:.1f} (ratio {hv[more] / hv[fewer]:.2f})")
    return Finding(o.experiment.key, f"{more} joints: front no better than {fewer} joints", bool(holds), numbers,
                   f"{more}-joint design (2) ~ {fewer}-joint design (1)")


def general_target2(o: Outcome) -> list[Finding]:
    g = o.grammar
    out = []
    exact = [r for r in o.feasible(3) if reaches(r)]
    one = o.picks[3][0]
    out.append(Finding(o.experiment.key, "3 joints reach E_x ~ 0", bool(exact),
                       f"{len(exact)} designs; (1) trial {one.number}, {one.layout}, E_tau {one.e_tau:.1f} N m" if exact
                       else f"least E_x {one.e_x:.3f} m", "E_x = 0"))
    fr = [describe(g, r) for r in front(o.rows[3])]
    cheaper = [d for d in fr if d.e_tau < one.e_tau and d.e_x <= SLIGHTLY]
    if cheaper:
        two = min(cheaper, key=lambda d: d.e_tau)
        c1, c2 = one.pitch_carried, two.pitch_carried
        out.append(Finding(o.experiment.key, f"the least-torque design with E_x <= {SLIGHTLY:g} m has shorter links on its"
                           " pitch joints than (1)", c2 < c1,
                           f"(1) trial {one.number} {one.layout}: {c1:.2f} m of link on pitch joints ({sum(one.lengths):.2f} m in all),"
                           f" E_tau {one.e_tau:.1f} N m; trial {two.number} {two.layout}: {c2:.2f} m ({sum(two.lengths):.2f} m),"
                           f" E_x {two.e_x:.3f} m, E_tau {two.e_tau:.1f} N m ({100 * (1 - two.e_tau / one.e_tau):.0f} % less)",
                           "(2) shorter links, much less torque"))
    tip_only = [d for d in fr if d.kinds[0] == "yaw" and d.kinds[-1] == "pitch" and set(d.kinds[1:-1]) <= {"yaw"}]
    out.append(Finding(o.experiment.key, "root joint yaw, only the tip joint pitch (E_x ~ 0 design)",
                       one.kinds == ["yaw", "yaw", "pitch"],
                       f"(1) {one.layout}; yaw-...-pitch on {len(tip_only)} of {len(fr)} front designs",
                       "yaw-yaw-pitch"))
    return out


def all_yaw_zero(o: Outcome, n: int) -> list[Described]:
    g = o.grammar
    hits = [r for r in o.feasible(n) if reaches(r) and r.result.e_tau < TAU_TOL]
    return [d for d in (describe(g, r) for r in hits) if all(k == "yaw" for k in d.kinds)]


def general_target3(o: Outcome) -> list[Finding]:
    out = []
    scara = all_yaw_zero(o, 4)
    zero4 = [r for r in o.feasible(4) if r.result.e_tau < TAU_TOL]
    if scara:
        best4 = min(scara, key=lambda d: d.e_x)
        numbers = (f"{len(scara)} designs ({sum(d.max_error < FINE_TOL for d in scara)} within 1 mm), best trial {best4.number}:"
                   f" E_x {best4.e_x:.4f} m, E_tau {best4.e_tau:.2g} N m, {best4.layout}, {'; '.join(best4.links)}")
    else:
        best = min(zero4, key=lambda r: r.result.e_x, default=None)
        numbers = "no design with E_tau ~ 0" if best is None else (
            f"least E_x with E_tau ~ 0: {best.result.e_x:.3f} m (trial {best.number}, worst target"
            f" {1000 * max_error(best):.0f} mm, {describe(o.grammar, best).layout})")
    out.append(Finding(o.experiment.key, "4 joints: an all-yaw (SCARA) design with E_x ~ 0 and E_tau ~ 0",
                       bool(scara), numbers, "E_x ~ 0, E_tau = 0"))
    both3 = [r for r in o.feasible(3) if reaches(r) and r.result.e_tau < TAU_TOL]
    zero3 = [r for r in o.feasible(3) if r.result.e_tau < TAU_TOL]
    best3 = most_accurate(o.rows[3])
    out.append(Finding(o.experiment.key, "3 joints: no design with both E_x ~ 0 and E_tau ~ 0", not both3,
                       f"least E_x {best3.result.e_x:.3f} m (E_tau {best3.result.e_tau:.0f} N m); least E_x at E_tau ~ 0 "
                       f"{min((r.result.e_x for r in zero3), default=float('nan')):.3f} m",
                       "E_x > 0, E_tau large"))
    return out


def root_yaw(outcomes: list[Outcome]) -> Finding:
    """Low-torque designs (E_tau <= the median of their front) of every general front have yaw roots."""
    low = high = low_yaw = high_yaw = 0
    pitch_low = []
    for o in outcomes:
        if o.grammar.catalog.name != "general":
            continue
        for n in o.experiment.joints:
            fr = front(o.rows[n])
            median = float(np.median([r.result.e_tau for r in fr]))
            for r in fr:
                root = describe(o.grammar, r).kinds[0]
                if r.result.e_tau <= median:
                    low += 1
                    low_yaw += root == "yaw"
                    if root != "yaw":
                        pitch_low.append(f"{o.experiment.key}/{n} trial {r.number}")
                else:
                    high += 1
                    high_yaw += root == "yaw"
    general = next(o.grammar for o in outcomes if o.grammar.catalog.name == "general")
    mounts = [general.catalog.root_joint_kind(b) for b in general.bases]
    yaw_mounts = mounts.count("yaw")
    numbers = (f"yaw roots: {low_yaw} of {low} low-torque front designs ({100 * low_yaw / max(low, 1):.0f} %, holds if"
               f" >= {100 * ROOT_YAW_SHARE:.0f} %), {high_yaw} of {high} high-torque ones; {yaw_mounts} of {len(mounts)} base"
               f" mounts are yaw" + (f"; not yaw: {', '.join(pitch_low)}" if pitch_low else ""))
    return Finding("general (all)", "root joints of low-torque designs are yaw joints",
                   low > 0 and low_yaw >= ROOT_YAW_SHARE * low, numbers, "yaw roots to escape gravity")


def actuator(o: Outcome, paper: list[str]) -> list[Finding]:
    g = o.grammar
    one = o.picks[3][0]
    fr = [describe(g, r) for r in front(o.rows[3])]
    layouts: dict[str, int] = {}
    for d in fr:
        layouts[d.layout] = layouts.get(d.layout, 0) + 1
    census = ", ".join(f"{k} {v}" for k, v in sorted(layouts.items(), key=lambda kv: -kv[1]))
    same = [d for d in (describe(g, r) for r in o.feasible(3)) if d.kinds == paper]
    if same:
        b = min(same, key=lambda d: (not reaches(d.record), d.e_tau if reaches(d.record) else d.e_x))
        theirs = f"best {'-'.join(paper)} design: trial {b.number}, E_x {b.e_x:.4f} m, E_tau {b.e_tau:.2f} N m, {', '.join(b.links)}"
    else:
        theirs = f"no feasible {'-'.join(paper)} design"
    return [Finding(o.experiment.key, f"chosen design (1) is {'-'.join(paper)}", one.kinds == paper,
                    f"trial {one.number}: {one.layout}, {', '.join(one.links)}; E_x {one.e_x:.4f} m, E_tau {one.e_tau:.2f} N m;"
                    f" front layouts: {census}; {theirs}", "-".join(paper))]


def findings(outcomes: list[Outcome]) -> list[Finding]:
    out: list[Finding] = []
    by_key = {o.experiment.key: o for o in outcomes}
    if "general_target1" in by_key:
        out += general_target1(by_key["general_target1"])
    if "general_target2" in by_key:
        out += general_target2(by_key["general_target2"])
    if "general_target3" in by_key:
        out += general_target3(by_key["general_target3"])
    if any(o.grammar.catalog.name == "general" for o in outcomes):
        out.append(root_yaw(outcomes))
    if "monitor" in by_key:
        out += actuator(by_key["monitor"], ["yaw", "pitch", "pitch"])
    if "lighting" in by_key:
        out += actuator(by_key["lighting"], ["pitch", "yaw", "yaw"])
    return out


# ------------------------------------------------------------------------------ figures


def figure(o: Outcome, path: Path) -> None:
    """Top row: the (E_x, E_tau) plane per joint count, front in red, designs (1) and (2)
    starred; below: those designs at every target, as lines through the joint origins to the end
    effector (joints coloured yaw or pitch, the base a black square, the targets green crosses)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    counts = list(o.experiment.joints)
    single = len(counts) == 1  # then the two designs sit side by side under one plot
    cols = 2 if single else len(counts)
    fig = plt.figure(figsize=(5.4 * cols, 9.4 if single else 13.0))
    grid = fig.add_gridspec(2 if single else 3, cols, height_ratios=[1.0, 1.4] if single else [1.0, 1.25, 1.25])
    targets = np.array([t.position for t in o.task.targets])
    for c, n in enumerate(counts):
        ax = fig.add_subplot(grid[0, :] if single else grid[0, c])
        pts = np.array([(r.result.e_x, r.result.e_tau) for r in o.feasible(n)]).reshape(-1, 2)
        fr = np.array([(r.result.e_x, r.result.e_tau) for r in front(o.rows[n])]).reshape(-1, 2)
        # Zoom on the front: every front design shows, far-off samples are counted, not drawn.
        right = 1.6 * max(float(fr[:, 0].max()) if len(fr) else 1.0, 0.05)
        top = 1.25 * max(float(fr[:, 1].max()) if len(fr) else 1.0, 1.0)
        outside = int(np.sum((pts[:, 0] > right) | (pts[:, 1] > top)))
        ax.scatter(pts[:, 0], pts[:, 1], s=6, c="tab:blue", alpha=0.35,
                   label=f"feasible designs ({len(pts)}, {outside} off the axes)")
        ax.plot(fr[:, 0], fr[:, 1], "o-", c="tab:red", ms=4, lw=1, label=f"Pareto front ({len(fr)})")
        for k, d in enumerate(o.picks[n]):
            ax.plot([d.e_x], [d.e_tau], marker="*", ms=17, c="gold", mec="k", zorder=5)
            ax.annotate(f"({k + 1})", (d.e_x, d.e_tau), textcoords="offset points", xytext=(9, 6), fontsize=12, weight="bold")
        ax.set_xlim(-0.02 * right, right)
        ax.set_ylim(-0.04 * top, top)
        ax.set_title(f"N_joint = {n}: {len(o.rows[n])} trials")
        ax.set_xlabel("E_x [m]")
        ax.set_ylabel("E_tau [N m]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
        for k, d in enumerate(o.picks[n]):
            ax3 = fig.add_subplot(grid[1, k] if single else grid[k + 1, c], projection="3d")
            _stick(ax3, d, targets, legend=(c == 0 and k == 0))
            ax3.set_title(f"N={n} ({k + 1}) trial {d.number}: {d.layout}\n"
                          f"E_x {d.e_x:.3f} m, E_tau {d.e_tau:.2f} N m", fontsize=10)
    fig.suptitle(o.experiment.title, fontsize=14)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=80)
    plt.close(fig)
    from PIL import Image  # matplotlib's own dependency

    # A 256-colour palette keeps the figure readable at a third of the size in the repository.
    Image.open(buffer).convert("RGB").quantize(256).save(path, optimize=True)


def _stick(ax: Any, d: Described, targets: np.ndarray, legend: bool) -> None:
    colors = {"yaw": "tab:orange", "pitch": "tab:purple", "tilted": "tab:gray"}
    every = [targets, np.asarray(d.record.design.base_xyz)[None, :]]
    for t in d.record.result.targets:
        q = np.asarray(t.q)
        pts = np.array([f[:3, 3] for f in d.chain.joint_frames(q)] + [d.chain.T_world_ee(q)[:3, 3]])
        every.append(pts)
        ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], "-", c="k", lw=1.6, alpha=0.55)
        for i, kind in enumerate(d.kinds):
            ax.scatter(*pts[i + 1], c=colors[kind], s=22, depthshade=False)
    for kind in sorted(set(d.kinds) | ({"yaw", "pitch"} if legend else set())):
        ax.scatter([], [], [], c=colors[kind], s=22, label=f"{kind} joint")
    ax.scatter(targets[:, 0], targets[:, 1], targets[:, 2], c="tab:green", s=40, marker="x", label="targets", depthshade=False)
    ax.scatter(*d.record.design.base_xyz, c="k", marker="s", s=30, label="base")
    allp = np.vstack(every)
    lo, hi = allp.min(axis=0) - 0.05, allp.max(axis=0) + 0.05
    span, mid = float((hi - lo).max()), (hi + lo) / 2
    ax.set_xlim(mid[0] - span / 2, mid[0] + span / 2)
    ax.set_ylim(mid[1] - span / 2, mid[1] + span / 2)
    ax.set_zlim(mid[2] - span / 2, mid[2] + span / 2)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=24, azim=-60)
    ax.set_xlabel("x [m]", fontsize=8)
    ax.set_ylabel("y [m]", fontsize=8)
    ax.set_zlabel("z [m]", fontsize=8)
    ax.tick_params(labelsize=7)
    if legend:
        ax.legend(fontsize=8, loc="upper left")


# ------------------------------------------------------------------------------ main


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", action="append", help="experiment key(s) to run (default: all)")
    parser.add_argument("--trials", type=int, help="override every experiment's trials per joint count")
    parser.add_argument("--seed", type=int, help="override every experiment's seed")
    parser.add_argument("--out", default=str(ROOT / "runs" / "paper"))
    parser.add_argument("--docs", default=str(ROOT / "docs"))
    parser.add_argument("--reuse", action="store_true", help="read the studies already in --out instead of searching")
    parser.add_argument("--no-plots", action="store_true")
    parser.add_argument("--sampler", default="tpe", help="tpe (the default search), tpe-plain (the search before issue 12), nsga2, random")
    args = parser.parse_args(argv)
    chosen = [e for e in EXPERIMENTS if not args.only or e.key in args.only]
    chosen = [replace(e, trials=args.trials or e.trials, seed=e.seed if args.seed is None else args.seed) for e in chosen]
    out = Path(args.out)
    print(f"E_x ~ 0: every target within {X_TOL * 1000:g} mm; E_tau ~ 0: below {TAU_TOL:g} N m; one study per joint count;"
          f" sampler {args.sampler}")
    outcomes = []
    for e in chosen:
        print(f"{e.key}: {e.title}; joints {', '.join(map(str, e.joints))}; {e.trials} trials per joint count; seed {e.seed}")
        o = run_experiment(e, out, args.reuse, print, args.sampler)
        outcomes.append(o)
        for n in e.joints:
            for k, d in enumerate(o.picks[n]):
                print(f"    N={n} ({k + 1}) {d.line()}")
        if not args.no_plots:
            figure(o, Path(args.docs) / f"{e.key}.png")
    keys = {e.key for e in chosen}
    print()
    print("reference designs (evaluated directly, not searched):")
    for key, what, data in REFERENCE_DESIGNS:
        if key in keys:
            task = load_task(ROOT / "examples" / f"{key}.toml")
            grammar = Grammar(task.catalog)
            design = Design.from_json(data)
            result = evaluate_design(grammar, task, design)
            print(f"  {key}: {what}")
            line = describe(grammar, TrialRecord(-1, 'COMPLETE', design, result, {})).line()
            if not result.feasible:  # its numbers are those of postures that pass through a part
                line += f"; INFEASIBLE: parts overlap by {result.violation:.3f} m at a target posture"
            print(f"    {line}")
    table = findings(outcomes)
    print()
    print(f"{'experiment':<17} {'holds':<6} finding")
    for f in table:
        print(f"{f.experiment:<17} {'yes' if f.holds else 'NO':<6} {f.claim}")
        print(f"{'':<24} here: {f.numbers}")
        if f.paper:
            print(f"{'':<24} paper: {f.paper}")
    walls = [w for o in outcomes for w in o.wall.values() if np.isfinite(w)]
    held = sum(f.holds for f in table)
    print(f"paper: {held} of {len(table)} findings hold; search wall time {sum(walls):.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
