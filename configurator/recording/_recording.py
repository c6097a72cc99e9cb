"""The run's Rerun recording: every candidate of the study, browsable on the ``trial`` timeline.

:func:`record_run` writes ``candidates.rrd`` from all finished trials of the study, so a resumed
study's recording holds the old trials and the new ones; it writes a temporary file and renames
it into place. The same study gives the same recording: no wall-clock timeline, no start-time
property, a recording id made from the task and study names.

Entity layout (the names are the constants below); everything temporal is on the sequence
timeline ``trial`` (the Optuna trial number):

- ``world/targets``, ``world/base_region`` (static): the task's targets (labelled ``target k``)
  and the box of allowed base positions.
- ``world/candidate``, cleared (recursively) at every trial before anything else, so a candidate
  with fewer parts leaves nothing of an earlier one:

  - ``pose_<k>``: the parts as boxes in their posture at target ``k`` (1-based, as the target
    labels): one box per catalog box of each part instance;
  - ``pose_zero`` instead, when the IK did not run (overlapping or failed designs): the zero
    posture, the overlapping parts in red;
  - ``errors``: a line from each target to the point reached (green within 1 mm, else red);
    ``reached``: those points; ``base``: where the base stands.

- ``instructions``: one markdown document per trial: a summary (joints, E_x, E_tau, or why the
  candidate was rejected) and its assembly instructions.
- ``front/candidates``: one point per feasible trial in (E_x, E_tau), coloured by joint count;
  the blueprint shows it from -inf to the time cursor. ``front/pareto`` and ``front/staircase``:
  the non-dominated set after each trial, ``front/current``: the trial at the cursor (the
  blueprint shows these at the cursor only). ``front/axes``, ``front/ticks`` (static): axes
  labelled in physical units. Both objectives are divided by the reference point (1.1 x the
  worst feasible value in the study) so the plot is square; E_tau points up.
- ``history/e_x``, ``history/e_tau`` (per feasible trial) and ``history/hypervolume`` (after
  every trial, as a fraction of the reference box): time series.

Cost: the per-trial data is gathered in numpy arrays and sent with one ``send_columns`` call per
entity and batch of :data:`BATCH_TRIALS` trials, not one ``log`` call per entity and trial. What
does not depend on the base position (the boxes, the assembly document and its instructions'
layout) is made once per derivation (``_scene._Derived``): a search revisits many.
"""

from __future__ import annotations

import functools
import os
import sys
import uuid
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
import optuna
import rerun as rr
import rerun.blueprint as rrb

from grammar import Derivation, Grammar, GrammarError

from ..evaluation._candidate import CandidateResult, build
from ..evaluation._design import Design
from ..results._results import TrialRecord, records
from ._scene import (
    TARGET_COLOR,
    REGION_COLOR,
    AXES_COLOR,
    JOINT_COLORS,
    POINT_UI,
    FRONT_UI,
    CURRENT_UI,
    LINE_UI,
    MARK_UI,
    _BOX_FILL,
    _JOINT_PACKED,
    _OVERLAP_PACKED,
    _TARGET_PACKED,
    _MISSED_PACKED,
    _FRONT_PACKED,
    _BASE_PACKED,
    quaternions_xyzw,  # noqa: F401 (read from here by the tests)
    Geometry,
    _Derived,
    _Rows,
    _Front,
    plot_xy,
    TIMELINE,
)
from ..evaluation._evaluate import REACHED as REACHED_TOLERANCE
from ..task._task import Task
from .._files import RECORDING_NAME

APPLICATION_ID = "configurator"

WORLD = "world"
TARGETS = "world/targets"
BASE_REGION = "world/base_region"
CANDIDATE = "world/candidate"
POSE = "world/candidate/pose_{k}"  # k = 1, 2, ...: the target number
POSE_ZERO = "world/candidate/pose_zero"
ERRORS = "world/candidate/errors"
REACHED = "world/candidate/reached"
BASE = "world/candidate/base"
INSTRUCTIONS = "instructions"
FRONT = "front"
FRONT_CANDIDATES = "front/candidates"
FRONT_PARETO = "front/pareto"
FRONT_STAIRCASE = "front/staircase"
FRONT_CURRENT = "front/current"
FRONT_AXES = "front/axes"
FRONT_TICKS = "front/ticks"
HISTORY_E_X = "history/e_x"
HISTORY_E_TAU = "history/e_tau"
HISTORY_HYPERVOLUME = "history/hypervolume"

#: Trials gathered before their columns are sent (bounds memory and chunk size).
BATCH_TRIALS = 256
#: A target counts as reached within this position error [m] (as ``Evaluation.reached``).
#: Axis ticks of the front, as fractions of the reference point.
TICKS = (0.0, 0.25, 0.5, 0.75, 1.0)
#: Derivations whose boxes and document are kept (a search revisits many of them; some 40 kB each).
DERIVATIONS_KEPT = 1024


@functools.cache
def _pose_paths(targets: int) -> tuple[str, ...]:
    return tuple(POSE.format(k=k) for k in range(1, targets + 1))


def reference_point(rows: Iterable[tuple[CandidateResult, bool]]) -> tuple[float, float]:
    """1.1 x the worst feasible (E_x, E_tau) (1 for an objective that is 0 throughout)."""
    feasible = [r for r, ok in rows if ok]
    worst = [max((getattr(r, k) for r in feasible), default=0.0) for k in ("e_x", "e_tau")]
    return (1.1 * worst[0] if worst[0] > 0.0 else 1.0, 1.1 * worst[1] if worst[1] > 0.0 else 1.0)


def blueprint() -> rrb.Blueprint:
    """The default layout: scrubbing the ``trial`` timeline browses the candidates.

    Left: the candidate at each target in 3D, above the histories of E_x, E_tau and the
    hypervolume. Right: the front (every candidate up to the cursor, the front and the candidate
    at the cursor) above the candidate's summary and assembly instructions.
    """
    up_to_cursor = rrb.VisibleTimeRange(
        TIMELINE, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative()
    )
    at_cursor = rrb.VisibleTimeRanges(
        timeline=TIMELINE, start=rrb.TimeRangeBoundary.cursor_relative(), end=rrb.TimeRangeBoundary.cursor_relative()
    )
    front = rrb.Spatial2DView(
        origin=FRONT,
        name="Pareto front (E_x right, E_tau up)",
        time_ranges=up_to_cursor,
        visual_bounds=rrb.VisualBounds2D(x_range=[-0.15, 1.15], y_range=[-1.15, 0.15]),
        overrides={f"/{p}": at_cursor for p in (FRONT_PARETO, FRONT_STAIRCASE, FRONT_CURRENT)},
    )
    histories = rrb.Horizontal(
        rrb.TimeSeriesView(origin=HISTORY_E_X, name="E_x [m]"),
        rrb.TimeSeriesView(origin=HISTORY_E_TAU, name="E_tau [N m]"),
        rrb.TimeSeriesView(origin=HISTORY_HYPERVOLUME, name="hypervolume / reference box"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(rrb.Spatial3DView(origin=WORLD, name="Candidate at each target"), histories, row_shares=[3, 1]),
            rrb.Vertical(front, rrb.TextDocumentView(origin=INSTRUCTIONS, name="Candidate"), row_shares=[1, 1]),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=TIMELINE),
    )


def _log_static(rec: rr.RecordingStream, task: Task, reference: tuple[float, float]) -> None:
    positions = np.array([t.position for t in task.targets], dtype=float).reshape(-1, 3)
    rec.log(WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log(
        TARGETS,
        rr.Points3D(positions, radii=MARK_UI, colors=TARGET_COLOR,
                    labels=[f"target {k}" for k in range(1, len(positions) + 1)], show_labels=len(positions) <= 12),
        static=True,
    )
    lo = np.array([r[0] for r in task.base_ranges], dtype=float)
    hi = np.array([r[1] for r in task.base_ranges], dtype=float)
    rec.log(
        BASE_REGION,
        rr.Boxes3D(centers=[(lo + hi) / 2], half_sizes=[(hi - lo) / 2], colors=REGION_COLOR,
                   fill_mode=rr.components.FillMode.MajorWireframe, labels=["allowed base positions"],
                   show_labels=False),
        static=True,
    )
    rec.log(FRONT_AXES, rr.LineStrips2D([[(0.0, -1.0), (0.0, 0.0), (1.0, 0.0)]], colors=AXES_COLOR, radii=LINE_UI),
            static=True)
    ticks, labels = [], []
    for f in TICKS:
        ticks.append((f, 0.04))
        labels.append(f"{f * reference[0]:.3g}")
        if f > 0.0:
            ticks.append((-0.06, -f))
            labels.append(f"{f * reference[1]:.3g}")
    ticks += [(1.0, 0.1), (0.0, -1.07)]
    labels += ["E_x [m]", "E_tau [N m]"]
    rec.log(FRONT_TICKS, rr.Points2D(ticks, labels=labels, radii=-1.0, colors=AXES_COLOR, show_labels=True), static=True)
    rec.log(HISTORY_E_X, rr.SeriesPoints(names="E_x [m]", colors=JOINT_COLORS[0], marker_sizes=2.0), static=True)
    rec.log(HISTORY_E_TAU, rr.SeriesPoints(names="E_tau [N m]", colors=JOINT_COLORS[3], marker_sizes=2.0), static=True)
    rec.log(HISTORY_HYPERVOLUME, rr.SeriesLines(names="hypervolume", colors=JOINT_COLORS[2]), static=True)


def summary(record: TrialRecord) -> str:
    """The markdown head of a trial's document: what it is and how it scored, or why not."""
    design, result, feasible = record.design, record.result, record.feasible
    lines = [f"## Trial {record.number}", ""]
    if design is None or result is None:
        return "\n".join(lines + [f"No design recorded (trial {record.state.lower()})."])
    base = ", ".join(f"{v:.3f}" for v in design.base_xyz)
    lines += [f"- joints: {design.joints}", f"- base at ({base}) m"]
    if not result.ok:
        lines += [f"- **failed**: {result.reason}"]
    elif result.violation > 0.0:
        pairs = "; ".join(f"{a} / {b} ({1000 * d:.1f} mm)" for a, b, d in result.overlaps)
        lines += [f"- **rejected, parts overlap** ({1000 * result.violation:.1f} mm beyond the allowance): {pairs}",
                  "- shown in the zero posture, the overlapping parts in red"]
    else:
        reached = sum(1 for t in result.targets if t.error < REACHED_TOLERANCE)
        lines += [f"- E_x = {result.e_x:.4f} m ({reached} of {len(result.targets)} targets within 1 mm)",
                  f"- E_tau = {result.e_tau:.3f} N m"]
        if result.rating_excess > 0.0:
            lines += [f"- above a module's rated torque by {result.rating_excess:.2f} N m"]
        if not feasible:
            lines += ["- not on the front: outside the modules' ratings, which this task requires"]
    return "\n".join(lines)


class _Recorder:
    """Gathers the trials' rows entity by entity and sends them in batches."""

    def __init__(self, rec: rr.RecordingStream, task: Task, grammar: Grammar, reference: tuple[float, float]) -> None:
        self.rec, self.task, self.grammar = rec, task, grammar
        self.front = _Front(reference)
        self.rows: dict[str, _Rows] = {}
        self.pending = 0
        self._front_rows: tuple[dict[str, Any], dict[str, Any]] | None = None
        self.derived: dict[Derivation, _Derived | None] = {}

    def _row(self, path: str, archetype: Any) -> _Rows:
        if path not in self.rows:
            self.rows[path] = _Rows(archetype)
        return self.rows[path]

    def flush(self) -> None:
        # The root's Clear goes first: a clear and data at the same trial are ordered by row id.
        for path in sorted(self.rows, key=lambda p: p != CANDIDATE):
            self.rows[path].send(self.rec, path)
        self.pending = 0

    def add(self, record: TrialRecord) -> None:
        n, task = record.number, self.task
        design, result, feasible = record.design, record.result, record.feasible
        self._row(CANDIDATE, rr.Clear).add(n, 0, per_row={"is_recursive": True})
        derived = None
        if design is not None:
            derived = self._derived(design)
            self._row(BASE, rr.Points3D).add(n, 1, positions=np.array([design.base_xyz], dtype=float),
                                             colors=_BASE_PACKED[None], radii=np.array([MARK_UI]))
        if derived is not None and result is not None:
            self._parts(n, derived.geometry, design.base_xyz, result)
        text = summary(record)
        if derived is not None:
            text += "\n\n" + derived.instructions(design.base_xyz, f"{task.name}: trial {n}")
        elif design is not None:
            text += "\n\nNo assembly: the design does not derive in this catalog."
        self._row(INSTRUCTIONS, rr.TextDocument).add(n, 0, per_row={"text": text, "media_type": rr.MediaType.MARKDOWN})
        self._front(n, design, result, feasible)
        self.pending += 1
        if self.pending >= BATCH_TRIALS:
            self.flush()

    def _derived(self, design: Design) -> _Derived | None:
        """The derivation's boxes and document, made once per derivation; None if it does not derive."""
        key = design.derivation
        if key not in self.derived:
            try:
                assembly = build(self.grammar, design)
            except GrammarError:
                assembly = None
            if len(self.derived) >= DERIVATIONS_KEPT:
                del self.derived[next(iter(self.derived))]
            self.derived[key] = None if assembly is None else _Derived(assembly, self.task.payload)
        return self.derived[key]

    def _parts(self, n: int, geometry: Geometry, base_xyz: Sequence[float], result: CandidateResult) -> None:
        if result.targets:
            q = np.array([t.q for t in result.targets], dtype=float)
            paths = _pose_paths(len(result.targets))
            highlight: set[str] = set()
        else:
            q, paths = np.zeros((1, geometry.dof)), [POSE_ZERO]
            highlight = {name for a, b, _ in result.overlaps for name in (a, b)}
        if len(geometry):
            T = geometry.box_poses(q, base_xyz)
            colors = geometry.colors
            if highlight:
                colors = np.where([name in highlight for name in geometry.names], _OVERLAP_PACKED, colors).astype(np.uint32)
            for path, T_k in zip(paths, T):  # the rows turn the rotations into quaternions when sent
                self._row(path, rr.Boxes3D).add(
                    n, len(geometry), per_row={"fill_mode": _BOX_FILL},
                    centers=T_k[:, :3, 3], half_sizes=geometry.half_sizes, rotations=T_k[:, :3, :3], colors=colors,
                    labels=geometry.labels,
                )
        if result.targets:
            targets = np.array([t.position for t in result.targets], dtype=float)
            reached = np.array([t.reached for t in result.targets], dtype=float)
            ok = np.array([t.error < REACHED_TOLERANCE for t in result.targets])
            colors = np.where(ok, _TARGET_PACKED, _MISSED_PACKED).astype(np.uint32)
            # One (targets, 2, 3) array of strips: Rerun converts an array at once, a list strip by strip.
            self._row(ERRORS, rr.LineStrips3D).add(n, len(targets), strips=np.stack([targets, reached], axis=1),
                                                   colors=colors, radii=np.full(len(targets), LINE_UI))
            self._row(REACHED, rr.Points3D).add(n, len(targets), positions=reached, colors=colors,
                                                radii=np.full(len(targets), POINT_UI))

    def _front(self, n: int, design: Design | None, result: CandidateResult | None, feasible: bool) -> None:
        front = self.front
        current = self._row(FRONT_CURRENT, rr.Points2D)
        if feasible:
            assert design is not None and result is not None
            xy = plot_xy([(result.e_x, result.e_tau)], front.reference)
            color = _JOINT_PACKED[(design.joints - 1) % len(_JOINT_PACKED)][None]
            label = f"trial {n}: {design.joints} joints, E_x {result.e_x:.4g} m, E_tau {result.e_tau:.4g} N m"
            self._row(FRONT_CANDIDATES, rr.Points2D).add(
                n, 1, per_row={"show_labels": False, "draw_order": 2.0},
                positions=xy, colors=color, radii=np.array([POINT_UI]), labels=[label])
            current.add(n, 1, per_row={"draw_order": 1.5}, positions=xy, colors=color, radii=np.array([CURRENT_UI]))
            self._row(HISTORY_E_X, rr.Scalars).add(n, 0, per_row={"scalars": result.e_x})
            self._row(HISTORY_E_TAU, rr.Scalars).add(n, 0, per_row={"scalars": result.e_tau})
            if front.add(result.e_x, result.e_tau, n):
                self._front_rows = None
        else:
            current.add(n, 0, per_row={"draw_order": 1.5}, positions=np.zeros((0, 2)), colors=np.zeros(0, np.uint32),
                        radii=np.zeros(0))
        # Re-logged at every trial, changed or not: the blueprint shows it at the cursor only.
        if self._front_rows is None:
            xy = front.plot()
            stairs = np.empty((max(2 * len(xy) - 1, 0), 2))
            stairs[0::2] = xy
            stairs[1::2, 0], stairs[1::2, 1] = xy[1:, 0], xy[:-1, 1]
            self._front_rows = (
                {"positions": xy, "colors": np.full(len(xy), _FRONT_PACKED, np.uint32), "radii": np.full(len(xy), FRONT_UI),
                 "labels": [f"trial {t}" for t in front.trials]},
                {"strips": [stairs] if len(xy) > 1 else [], "colors": np.full(int(len(xy) > 1), _FRONT_PACKED, np.uint32)},
            )
        points, strips = self._front_rows
        self._row(FRONT_PARETO, rr.Points2D).add(n, len(points["positions"]), per_row={"show_labels": False, "draw_order": 1.0},
                                                 **points)
        self._row(FRONT_STAIRCASE, rr.LineStrips2D).add(n, len(strips["strips"]), per_row={"draw_order": 0.5}, **strips)
        self._row(HISTORY_HYPERVOLUME, rr.Scalars).add(n, 0, per_row={"scalars": front.hypervolume})


def recording_id(task: Task) -> str:
    """The same for every recording of one run's study (so the viewer knows them as one)."""
    # The study is named after the task (search._search.create_study).
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"configurator/{task.name}/{task.name}"))


def _spawn_or_warn() -> str | None:
    """A live viewer's URL, or None (and a warning) when none can start: the file is written anyway."""
    from .._errors import ConfiguratorError
    from ._view import spawn_viewer

    try:
        return spawn_viewer()
    except ConfiguratorError as exc:
        print(f"configurator: no live viewer: {exc}; writing the recording only", file=sys.stderr)
        return None


class LiveRecording:
    """An Optuna callback that streams every finished trial to a live viewer at ``url``.

    The saved recording scales the front by the study's worst feasible point, known only at the
    end; live, the scale is fixed by the first feasible candidate (x 2), so later points may
    fall outside the unit box. Only the trials of this process are streamed.
    """

    def __init__(self, url: str, task: Task, grammar: Grammar) -> None:
        self.task, self.grammar, self.url = task, grammar, url
        self.rec: rr.RecordingStream | None = None
        self.recorder: _Recorder | None = None
        self.waiting: list[TrialRecord] = []

    def _start(self, reference: tuple[float, float]) -> None:
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id(self.task), send_properties=False)
        rec.set_log_time_enabled(False)
        rec.set_sinks(rr.GrpcSink(self.url), default_blueprint=blueprint())
        rec.send_recording_name(f"{self.task.name} (live)")
        _log_static(rec, self.task, reference)
        self.rec, self.recorder = rec, _Recorder(rec, self.task, self.grammar, reference)

    def __call__(self, row: TrialRecord) -> None:
        """Stream one finished trial (``solve``'s ``on_trial``)."""
        if self.recorder is None:
            # Candidates before the first feasible one wait for the front's scale.
            self.waiting.append(row)
            if not row.feasible:
                return
            self._start((2.0 * max(row.result.e_x, 1e-3), 2.0 * max(row.result.e_tau, 1e-3)))
            rows, self.waiting = self.waiting, []
        else:
            rows = [row]
        for r in rows:
            self.recorder.add(r)
        self.recorder.flush()

    def close(self) -> None:
        if self.rec is not None:
            self.rec.flush()
            self.rec.disconnect()


def live_recording(task: Task, grammar: Grammar) -> LiveRecording | None:
    """A live stream to a (spawned) viewer, or None with a warning when no viewer can start."""
    url = _spawn_or_warn()
    return None if url is None else LiveRecording(url, task, grammar)


def record_run(run_dir: Path, task: Task, grammar: Grammar, study: optuna.Study, spawn: bool = False) -> Path:
    """Write ``run_dir/candidates.rrd`` from every finished trial of ``study``; returns its path.

    With ``spawn`` the recording also streams to a native Rerun viewer (started if none listens
    on the default port).
    """
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    path = run_dir / RECORDING_NAME
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    rows = records(study, task.within_rating)
    reference = reference_point((r.result, r.feasible) for r in rows if r.result is not None)

    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id(task), send_properties=False)
    rec.set_log_time_enabled(False)
    layout = blueprint()
    try:
        url = _spawn_or_warn() if spawn else None
        if url is not None:
            rec.set_sinks(rr.FileSink(str(tmp)), rr.GrpcSink(url), default_blueprint=layout)
        else:
            rec.save(tmp, default_blueprint=layout)
        rec.send_recording_name(f"{task.name}: {len(rows)} trials")
        _log_static(rec, task, reference)
        recorder = _Recorder(rec, task, grammar, reference)
        for row in rows:
            recorder.add(row)
        recorder.flush()
        rec.flush()
    except BaseException:
        rec.disconnect()
        tmp.unlink(missing_ok=True)
        raise
    rec.disconnect()
    os.replace(tmp, path)
    return path
