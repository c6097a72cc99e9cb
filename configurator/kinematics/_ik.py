"""Inverse kinematics for a batch of targets: a compiled Levenberg-Marquardt over many starts.

One call solves every target of a candidate from every start posture at once (the steps are
in :mod:`configurator._lm`, compiled once per joint count):

1. **Accuracy** - from each of ``starts`` postures (q = 0 first, then fixed pseudo-random
   points within the limits), ``first_iterations`` projected LM steps on ``||r||^2``; samples
   not yet converged (residual >= 1e-9 m) get the rest of ``iterations``. Limits are held by
   clamping every step and freezing joints pushed against a limit.
2. **Torque** - only where a posture can move without losing accuracy (more joints than the
   target has dimensions, or J rank deficient there): from up to ``torque_starts`` distinct
   accurate postures per target, ``torque_iterations`` Gauss-Newton steps on
   ``||r||^2 + w ||tau||^2``, ``w = torque_weight / torque_scale^2`` (the same pull on any
   robot; :func:`configurator._kinematics.torque_scale`), then ``polish_iterations`` plain
   steps that give back the accuracy the penalty took. A result is kept only if its residual
   is within ``tolerance`` of the plain result it started from: accuracy is never traded.
3. **Choice** - per target, among all results within ``tolerance`` [m] of the smallest
   residual, the lowest ``||tau||`` wins (lexicographic: accuracy first, then torque). With
   ``torque_weight = 0`` (plain IK) the smallest residual wins and phase 2 is skipped.
4. **Collisions** - given a ``posture_check`` (postures -> penetration beyond the allowances
   [m], 0 when collision-free; built by the caller, the IK knows only the chain), the chosen
   postures are checked; for a target whose posture collides, the choice of step 3 is made
   again among its collision-free results only. A target with no free result as accurate as its
   best colliding one is solved again
   (accuracy steps only) from ``retry_starts`` more postures: first the free postures chosen at
   the other targets (a neighbouring target's branch is usually free here too), then fresh
   pseudo-random ones. Where still none is free, the least penetrating result is kept and its
   depth reported (``IKSolution.collision``).
5. **Sequence** (``sequence``, for a task whose targets are visited in order): every target is
   solved once more (accuracy steps) from its neighbours' chosen postures; from the second
   target on, the choice is made again among the results as accurate as step 3's choice (and,
   where that one is collision-free, free too): the one nearest in joint space (Euclidean, rad)
   to the previous target's chosen posture, so that the arm does not flip its elbow between two
   near targets when a near posture exists. The first target keeps its choice.

Reachability is the caller's business: judge it by the returned errors, never by a status.

Residual ``r`` [m]: ``p_world_ee - x_ref`` for a position target. An orientation target adds
``w_o (R_world_ee[:, 2] - axis)`` (tool axis: the end effector's z along a unit vector) or
``w_o / sqrt(2) vec(R_world_ee - R_ref)`` (full rotation), ``w_o = orientation_weight``
[m/rad]. The added norm is ``2 w_o sin(theta / 2)`` in both cases, ``theta`` [rad] the angle
between the axes or of ``R_ref^T R_world_ee``: 1 rad of orientation error weighs about like
``w_o`` metres of position error. Reported errors stay separate: position [m] and ``theta``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import numpy as np

from grammar import SerialChain

from ._compile import BatchCall
from ._kinematics import pack, torque_scale
from ._lm import REF_POSE, REF_POSITION, layout, solver_function
from ..task._target import Target

CONVERGED = 1e-9  #: [m] a sample with this residual needs no more accuracy steps
RANK_GAP = 1e-6  #: below this (smallest Cholesky pivot of J^T J / mean diagonal) J is rank deficient


@dataclass(frozen=True)
class IKOptions:
    """Solver settings; the defaults are what ``benchmarks/ik.py`` measured.

    Attributes:
        starts: start postures per target (q = 0 is the first).
        oriented_starts: the same when some target has an orientation: pose IK has more
            local minima (8 starts reached 95-98 % of random 6-joint poses, 16 reached 99-100 %).
        iterations: accuracy steps; after ``first_iterations`` of them only the samples not yet
            converged (residual >= 1e-9 m) go on. torque_iterations, polish_iterations: phase 2.
        torque_weight: [m^2] pull of ``||tau||^2`` relative to ``||r||^2``, before scaling by
            the robot's torque scale; 0 disables the torque phase (plain IK, min residual).
        orientation_weight: [m/rad] how much 1 rad of orientation error weighs.
        tolerance: [m] residuals this close count as the same accuracy.
        torque_starts: distinct accurate postures per target that get the torque phase.
        retry_starts: more starts for a target whose results all collide (step 4); 0 disables.
        seed: of the pseudo-random start postures (results are deterministic).
        sequence: step 5, the targets as an ordered sequence (off: each target on its own).
    """

    starts: int = 8
    oriented_starts: int = 16
    iterations: int = 20
    first_iterations: int = 10
    torque_iterations: int = 25
    polish_iterations: int = 5
    torque_weight: float = 0.3
    orientation_weight: float = 0.3
    tolerance: float = 1e-7
    torque_starts: int = 2
    retry_starts: int = 16
    seed: int = 0
    sequence: bool = False


@dataclass(frozen=True)
class IKSolution:
    """Per target (T targets, N joints) the chosen posture and what it reaches.

    Attributes:
        q: (T, N) [rad]. p_world_ee: (T, 3) [m]. R_world_ee: (T, 3, 3).
        position_error: (T,) ||p_world_ee - position|| [m].
        orientation_error: (T,) angle [rad] to the target rotation or axis; 0 without one.
        tau: (T, N) static gravity torque [N m].
        collision: (T,) penetration beyond the allowances [m] of the chosen posture; 0 when it
            is collision-free or no posture check was given.
    """

    q: np.ndarray
    p_world_ee: np.ndarray
    R_world_ee: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray
    tau: np.ndarray
    collision: np.ndarray | None = None


#: postures (B, N) [rad] -> (B,) penetration beyond the allowances [m], exactly 0 when free.
PostureCheckFn = Callable[[np.ndarray], np.ndarray]


def start_postures(chain: SerialChain, starts: int, seed: int = 0) -> np.ndarray:
    """(starts, N) [rad]: q = 0 (clamped into the limits), then pseudo-random points in them."""
    return _start_postures(tuple(chain.lower), tuple(chain.upper), starts, seed).copy()


@lru_cache(maxsize=256)
def _start_postures(lo: tuple, hi: tuple, starts: int, seed: int) -> np.ndarray:
    lo_, hi_ = np.array(lo), np.array(hi)
    u = np.random.default_rng(seed).uniform(size=(max(starts - 1, 0), len(lo)))
    return np.vstack([np.clip(np.zeros(len(lo)), lo_, hi_), lo_ + u * (hi_ - lo_)])[:starts]


def _references(targets: list[Target], weight: float) -> tuple[np.ndarray, bool]:
    oriented = any(t.rotation is not None or t.axis is not None for t in targets)
    ref = np.zeros((REF_POSE if oriented else REF_POSITION, len(targets)))
    for k, t in enumerate(targets):
        ref[0:3, k] = t.position
        if t.rotation is not None:
            ref[3:12, k] = np.asarray(t.rotation, dtype=float).reshape(-1, order="F")
            ref[12:15, k] = weight / np.sqrt(2.0)
        elif t.axis is not None:
            ref[9:12, k] = t.axis  # the third column of R_ref; the other two carry no weight
            ref[14, k] = weight
    return ref, oriented


_calls: dict[tuple, BatchCall] = {}
CHUNK = 256  #: samples per call of a mapped solver: at most CHUNK mapped sizes per solver, whatever the task


def _call(key: tuple, batch: int) -> BatchCall:
    call = _calls.get(key + (batch,))
    if call is None:
        call = _calls[key + (batch,)] = BatchCall(solver_function(*key), batch, per_sample=2)
    return call


def _run(key: tuple, batch: int, q0: np.ndarray, ref: np.ndarray, shared: list) -> dict[str, np.ndarray]:
    """Evaluate the solver ``key`` (arguments of :func:`solver_function`) on ``batch`` samples;
    results one row per sample, split by :func:`configurator._lm.layout`.

    The samples go ``CHUNK`` at a time (the last call takes the rest): the mapped functions and
    their buffers, kept for reuse, stay bounded however many targets and starts a task has."""
    out = np.concatenate([_call(key, min(CHUNK, batch - k))(q0[:, k : k + CHUNK], ref[:, k : k + CHUNK], *shared)
                          for k in range(0, batch, CHUNK)])
    result = {name: out[:, part] for name, part in layout(q0.shape[0]).items()}
    result["rho"], result["gap"] = result["rho"][:, 0], result["gap"][:, 0]
    return result


def _torque_candidates(rho: np.ndarray, q: np.ndarray, torque: np.ndarray, movable: np.ndarray,
                       options: IKOptions) -> np.ndarray:
    """Flat sample indices worth a torque phase: per target, up to ``torque_starts`` distinct
    postures (1e-3 rad apart) as accurate as the best and ``movable`` (with a self-motion),
    lowest torque first.

    Starts that converged to the same posture would all descend the same way: one is enough.
    """
    T, S = rho.shape
    q = q.reshape(T, S, -1)
    # apart[k, s, c]: postures s and c of target k differ by more than 1e-3 rad in some joint.
    apart = np.max(np.abs(q[:, :, None, :] - q[:, None, :, :]), axis=3) > 1e-3
    best = np.min(np.where(np.isnan(rho), np.inf, rho), axis=1, keepdims=True)
    available = (rho <= best + options.tolerance) & movable & ~np.isnan(torque)
    rows = np.arange(T)
    picked = []
    for _ in range(options.torque_starts):  # greedy: lowest torque first, then the next one apart
        s = np.argmin(np.where(available, torque, np.inf), axis=1)
        ok = available[rows, s]
        picked.append(rows[ok] * S + s[ok])
        available &= apart[rows, s]
    return np.sort(np.concatenate(picked))


def solve_ik(chain: SerialChain, targets: list[Target], options: IKOptions = IKOptions(),
             posture_check: PostureCheckFn | None = None) -> IKSolution:
    """Postures for ``targets`` on ``chain`` (payload as the chain carries it), see the module docstring."""
    ref, oriented = _references(targets, options.orientation_weight)
    n, T, S = chain.dof, len(targets), options.oriented_starts if oriented else options.starts
    if T == 0:
        return IKSolution(np.zeros((0, n)), np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros(0), np.zeros(0),
                          np.zeros((0, n)))
    params, lo, hi = pack(chain), chain.lower, chain.upper
    # Sample b = k * S + s: target k from start s.
    q0 = np.tile(_start_postures(tuple(lo), tuple(hi), S, options.seed), (T, 1)).T
    refs = np.repeat(ref, S, axis=1)
    first = min(options.first_iterations, options.iterations)
    plain = _run((n, oriented, "plain", (first,)), T * S, q0, refs, [params, lo, hi])
    slow = np.flatnonzero(~(plain["rho"] < CONVERGED))
    if options.iterations > first and slow.size:
        # Only samples not yet converged get the remaining steps (LM only ever lowers rho).
        more = _run((n, oriented, "plain", (options.iterations - first,)), slow.size, plain["q"][slow].T,
                    refs[:, slow], [params, lo, hi])
        for key in plain:
            plain[key][slow] = more[key]
    plain["target"] = np.repeat(np.arange(T), S)
    plain["torque"] = np.linalg.norm(plain["tau"], axis=1)
    pool = plain
    regularise = options.torque_weight > 0 and options.torque_starts > 0
    if regularise and (options.torque_iterations or options.polish_iterations):
        # A posture can move without losing accuracy only if the arm has more joints than the
        # target has dimensions, or J is rank deficient there; elsewhere skip the phase.
        dims = np.array([6 if t.rotation is not None else 5 if t.axis is not None else 3 for t in targets])
        movable = (n > dims)[:, None] | (plain["gap"].reshape(T, S) < RANK_GAP)
        picked = _torque_candidates(plain["rho"].reshape(T, S), plain["q"], plain["torque"].reshape(T, S), movable,
                                    options)
        if picked.size:
            w = options.torque_weight / torque_scale(chain) ** 2
            counts = (options.torque_iterations, options.polish_iterations)
            reg = _run((n, oriented, "torque", counts), picked.size, plain["q"][picked].T, refs[:, picked],
                       [params, lo, hi, w])
            reg["target"] = plain["target"][picked]
            reg["torque"] = np.linalg.norm(reg["tau"], axis=1)
            # Keep a torque result only where it is as accurate as the plain result it came from.
            keep = reg["rho"] <= plain["rho"][picked] + options.tolerance
            pool = {key: np.concatenate([plain[key], reg[key][keep]]) for key in plain}
    chosen = _choose(pool, T, options.tolerance, regularise)
    collision = np.zeros(T)
    if posture_check is not None:
        unchecked = chosen
        chosen, collision = _collision_free(pool, chosen, T, options.tolerance, regularise, posture_check)
        # Stuck: no free result, or only free results less accurate than a colliding one.
        stuck = np.flatnonzero((collision > 0.0) | (pool["rho"][chosen] > pool["rho"][unchecked] + options.tolerance))
        if stuck.size and options.retry_starts > 0:
            free = pool["q"][chosen[np.setdiff1d(np.arange(T), stuck)]]
            retry = _retry(n, oriented, stuck, free, ref, [params, lo, hi], options)
            pool = {key: np.concatenate([pool[key], retry[key]]) for key in pool}
            # Choose again from the start: a stuck target's free but inaccurate choice must not
            # hide an accurate free result of the retry.
            chosen, collision = _collision_free(pool, _choose(pool, T, options.tolerance, regularise), T,
                                                options.tolerance, regularise, posture_check)
    if options.sequence and T > 1:
        # Each target also from its neighbours' chosen postures: the near branch may be one no
        # fixed start reaches.
        near = _neighbours(n, oriented, pool["q"][chosen], ref, [params, lo, hi], options)
        pool = {key: np.concatenate([pool[key], near[key]]) for key in pool}
        chosen = _in_sequence(pool, chosen, collision, options.tolerance, posture_check)
    R = pool["R"][chosen].reshape(T, 3, 3).transpose(0, 2, 1)  # column-major in, rows out
    error = np.linalg.norm(pool["p"][chosen] - ref[0:3].T, axis=1)
    return IKSolution(pool["q"][chosen], pool["p"][chosen], R, error, _orientation_error(R, targets),
                      pool["tau"][chosen], collision)


def _retry(n: int, oriented: bool, stuck: np.ndarray, free: np.ndarray, ref: np.ndarray, shared: list,
           options: IKOptions) -> dict[str, np.ndarray]:
    """Step 4's second round: pool rows for the ``stuck`` targets from ``retry_starts`` postures
    each, the other targets' free postures ``free`` (M, N) first, then pseudo-random ones."""
    lo, hi = shared[1], shared[2]
    extra = _start_postures(tuple(lo), tuple(hi), options.retry_starts + 1, options.seed + 1)[1:]
    starts = np.vstack([free, extra])[:options.retry_starts]
    R = starts.shape[0]
    q0 = np.tile(starts, (stuck.size, 1)).T
    refs = np.repeat(ref[:, stuck], R, axis=1)
    out = _run((n, oriented, "plain", (options.iterations,)), stuck.size * R, q0, refs, shared)
    out["target"] = np.repeat(stuck, R)
    out["torque"] = np.linalg.norm(out["tau"], axis=1)
    return out


def _collision_free(pool: dict[str, np.ndarray], chosen: np.ndarray, T: int, tolerance: float, by_torque: bool,
                    posture_check: PostureCheckFn) -> tuple[np.ndarray, np.ndarray]:
    """Step 4 of the module docstring: (chosen pool indices, (T,) penetration [m] of each)."""
    depth = np.asarray(posture_check(pool["q"][chosen]), dtype=float)
    bad = np.flatnonzero(depth > 0.0)
    if bad.size == 0:
        return chosen, depth
    # Only the results of the colliding targets are checked; the others keep their choice.
    rows = np.flatnonzero(np.isin(pool["target"], bad))
    depth_rows = np.asarray(posture_check(pool["q"][rows]), dtype=float)
    free = {key: pool[key] for key in ("target", "torque")}
    free["rho"] = pool["rho"].copy()
    free["rho"][rows[depth_rows > 0.0]] = np.inf
    again = _choose(free, T, tolerance, by_torque)[bad]
    chosen, depth = chosen.copy(), depth.copy()
    chosen[bad] = again
    depth[bad] = 0.0
    # Targets without a free result: the least penetrating one.
    for k in bad:
        mine = pool["target"][rows] == k
        if not np.any(depth_rows[mine] == 0.0):
            j = int(np.argmin(np.where(mine, depth_rows, np.inf)))
            chosen[k], depth[k] = rows[j], depth_rows[j]
    return chosen, depth


def _neighbours(n: int, oriented: bool, q: np.ndarray, ref: np.ndarray, shared: list,
                options: IKOptions) -> dict[str, np.ndarray]:
    """Pool rows: target k solved (accuracy steps) from the chosen postures ``q`` (T, N) of
    targets k - 1 and k + 1."""
    T = q.shape[0]
    target = np.concatenate([np.arange(1, T), np.arange(0, T - 1)])
    start = np.concatenate([q[:-1], q[1:]])
    out = _run((n, oriented, "plain", (options.iterations,)), target.size, start.T, ref[:, target], shared)
    out["target"] = target
    out["torque"] = np.linalg.norm(out["tau"], axis=1)
    return out


def _in_sequence(pool: dict[str, np.ndarray], chosen: np.ndarray, collision: np.ndarray, tolerance: float,
                 posture_check: PostureCheckFn | None) -> np.ndarray:
    """Step 5 of the module docstring: per target from the second on, the pool index of the
    result nearest the previous target's chosen posture among those as accurate as ``chosen``
    (and free where ``chosen`` is)."""
    rho = np.where(np.isnan(pool["rho"]), np.inf, pool["rho"])
    out = chosen.copy()
    for k in range(1, chosen.size):
        rows = np.flatnonzero((pool["target"] == k) & (rho <= rho[chosen[k]] + tolerance))
        if posture_check is not None and collision[k] == 0.0 and rows.size > 1:
            rows = rows[np.asarray(posture_check(pool["q"][rows]), dtype=float) == 0.0]
        if rows.size:
            out[k] = rows[int(np.argmin(np.linalg.norm(pool["q"][rows] - pool["q"][out[k - 1]], axis=1)))]
    return out


def _choose(pool: dict[str, np.ndarray], T: int, tolerance: float, by_torque: bool) -> np.ndarray:
    """Per target the pool index of the best result: least residual, then (within ``tolerance``)
    least torque when ``by_torque``. NaN residuals lose to everything."""
    rho = np.where(np.isnan(pool["rho"]), np.inf, pool["rho"])
    best = np.full(T, np.inf)
    np.minimum.at(best, pool["target"], rho)
    score = rho
    if by_torque:
        same = rho <= best[pool["target"]] + tolerance
        score = np.where(same, np.nan_to_num(pool["torque"], nan=np.inf), np.inf)
    order = np.lexsort((rho, score, pool["target"]))  # by target, then score, then residual
    first = np.searchsorted(pool["target"][order], np.arange(T))
    return order[first]


def _orientation_error(R: np.ndarray, targets: list[Target]) -> np.ndarray:
    """Angle [rad]: of R_ref^T R for a rotation target, between z and the axis for an axis target."""
    out = np.zeros(len(targets))
    for k, t in enumerate(targets):
        if t.rotation is not None:
            # ||R - R_ref||_F = 2 sqrt(2) sin(theta / 2): well conditioned at small angles.
            chord = np.linalg.norm(R[k] - np.asarray(t.rotation)) / (2.0 * np.sqrt(2.0))
        elif t.axis is not None:
            chord = np.linalg.norm(R[k][:, 2] - np.asarray(t.axis)) / 2.0
        else:
            continue
        out[k] = 2.0 * np.arcsin(min(chord, 1.0)) if np.isfinite(chord) else np.nan
    return out
