"""Tuning on a reference drive: `vestim tune` chooses the estimators' settings on the part of a drive that has a velocity reference.

Every registered estimator with a search space (:attr:`vestim.estimators.registry.Estimator.search`)
is tuned once per options type: the SMO's :class:`~vestim.physics.params.ObserverGains` (the
vehicle file's ``[observer]``), the Kalman filters' :class:`~vestim.physics.kalman_tuning.KalmanTuning`
(``[filter]``, one for the EKF and the UKF: tuned by the first registered, the EKF).

The tuning part (``t < until``) is cut in time into :data:`SEARCH_BLOCKS` blocks to search on
and a later one, the last :data:`HELD_OUT_SHARE` of it, held out.  The search is optuna's TPE
sampler (seeded: the same log and seed give the same settings) over log-uniform ranges; its
first trial is the file's own settings.  A trial's score is the **worst** of its blocks' scores:
settings must hold on every stretch of the drive, not on its average (a setting that fits one
manoeuvre and loses on the next is what over-fitting looks like on a drive).  Each trial runs
the estimator over the search blocks from their first sample through the estimator's runner,
and reports the worst score so far after each block: a trial worse than the median of the
earlier trials at the same point is pruned (optuna's median pruner).

Then the :data:`FINALISTS` best settings found and the file's own run over the whole tuning
part and are scored on the held-out block, which the search never saw.  The finalist whose
worst block, the held-out one included, is best is written, and only if it scores better on
the held-out block than the file's settings; otherwise the file's are kept, and the summary
says so.
On the Stanford drive, tuned without this gate, the settings scored worse than the untuned file
on held-out driving (docs/generalization.md).
Why optuna and not scipy's optimisers: the score of an observer over a drive is noisy in its
settings and costly per run, and TPE with pruning spends fewer full runs than a population
search; it also gives seeding and a trial history for free.

The score: sideslip RMSE [deg] plus :data:`VX_WEIGHT` deg per m/s of vx RMSE, over the
tuning part (``t < until``); nothing after ``until`` is read.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, replace

import numpy as np

from vestim.errors import InputError, shown
from vestim.estimators import estimators
from vestim.estimators.base import EstimateArrays, default_initial
from vestim.estimators.friction import LOG_FRICTION_DEFAULT, adaptation_for
from vestim.estimators.offsets import remove_offsets
from vestim.io.log_checks import DEFAULT_CHECKS
from vestim.io.logs import check_consistency
from vestim.physics.kalman_tuning import KalmanTuning
from vestim.physics.params import ObserverGains, VehicleFile
from vestim.pipeline.log_estimate import measurements_from_log

#: Trials per options type by default.
DEFAULT_TRIALS = 150
#: Blocks in time of the search part: a trial scores its worst block, reported after each (and may be pruned).
SEARCH_BLOCKS = 3
#: The share of the tuning part, at its end, held out of the search to accept or refuse what it found.
HELD_OUT_SHARE = 0.25
#: The search's best trials the held-out block chooses among.
FINALISTS = 5
#: Trials before the pruner prunes any (the median needs a few to mean something).
PRUNE_STARTUP_TRIALS = 10
#: Weight of vx in the score: degrees of sideslip RMSE per m/s of vx RMSE.
VX_WEIGHT = 0.1
#: The score of a trial whose estimate is not finite (it diverged).
DIVERGED_SCORE = 1.0e3
#: Fewest samples of the tuning part.
MIN_TUNE_SAMPLES = 500
#: Where each options type is written in the vehicle file.
TABLES = {ObserverGains: "observer", KalmanTuning: "filter"}


@dataclass(frozen=True)
class Tuned:
    """What tuning one options type gave."""

    estimator: str  # the estimator it was tuned with
    table: str  # the vehicle file's table it goes to
    before: float  # the file's settings' score on the search part (the worst of its blocks)
    after: float  # the chosen settings' score there
    options: object  # the settings chosen (the file's if ``kept``)
    trials: int
    pruned: int
    held_out_before: float = math.nan  # the file's settings' score on the held-out block
    held_out_after: float = math.nan  # the best of the finalists on the held-out block
    kept: bool = False  # the file's settings kept: the search found nothing better, or nothing that scored better on the held-out block


@dataclass(frozen=True)
class TuneResult:
    """The tuned vehicle file and what tuning found."""

    vehicle_file: VehicleFile  # the input file with [observer] and [filter] chosen
    tuned: tuple  # Tuned, one per options type
    until: float  # s: tuned on t < until
    samples: int
    seconds: float

    def summary(self) -> str:
        lines = [
            f"tuned on {self.samples} samples with t < {self.until:g} s in {self.seconds:.1f} s (score: sideslip RMSE [deg] + {VX_WEIGHT:g} x vx RMSE [m/s]; "
            f"searched on the first {100 * (1 - HELD_OUT_SHARE):.0f}% as its worst of {SEARCH_BLOCKS} blocks, the last {100 * HELD_OUT_SHARE:.0f}% held out)"
        ]  # fmt: skip
        for item in self.tuned:
            if not item.kept:
                verdict = f"held out {item.held_out_before:.4g} -> {item.held_out_after:.4g}"
            elif item.held_out_after == item.held_out_before:
                verdict = f"the file's settings kept (the search found nothing better; held out {item.held_out_before:.4g})"
            else:
                verdict = f"the file's settings kept (the search's best scored {item.held_out_after:.4g} on the held-out block against their {item.held_out_before:.4g})"
            lines.append(f"  [{item.table}] with {item.estimator}: score {item.before:.4g} -> {item.after:.4g}, {verdict} ({item.trials} trials, {item.pruned} pruned)")
        return "\n".join(lines)


def _score(result_vx, result_vy, vx, beta) -> float:
    error = np.degrees(np.arctan2(result_vy, result_vx) - beta)
    if not (np.all(np.isfinite(error)) and np.all(np.isfinite(result_vx))):
        return DIVERGED_SCORE
    return float(math.sqrt(np.mean(error**2)) + VX_WEIGHT * math.sqrt(np.mean((result_vx - vx) ** 2)))


class _Objective:
    """One estimator over the tuning part, a piece at a time: ``objective(trial)`` for optuna."""

    def __init__(self, estimator, vehicle, times, rows, reference, friction, pruned_error):
        self.estimator, self.vehicle, self.times, self.rows, self.friction = estimator, vehicle, times, rows, friction
        self.vx, self.beta = reference
        self.initial = default_initial(rows[:1], vehicle.wheel_radius)
        held_out = int(round(times.size * (1.0 - HELD_OUT_SHARE)))
        self.bounds = [*np.linspace(0, held_out, SEARCH_BLOCKS + 1).astype(int), times.size]  # the search blocks, then the held-out one
        self.pruned_error = pruned_error

    def run(self, options, trial=None, held_out: bool = False) -> float:
        """The worst block score over the search blocks (``trial``: reported after each, pruned); ``held_out``: the held-out block's score."""
        arguments = (self.vehicle, options, self.initial) if self.friction is None else (self.vehicle, options, self.initial, self.friction)
        runner = self.estimator.runner(*arguments)
        arrays = EstimateArrays.empty(self.times.size)
        worst = -math.inf
        blocks = list(zip(self.bounds[:-1], self.bounds[1:]))
        for step, (start, stop) in enumerate(blocks if held_out else blocks[:-1]):
            next_time = self.times[stop] if stop < self.times.size else math.nan
            runner.run(self.times[start:stop], self.rows[start:stop], arrays.part(start, stop), next_time)
            estimate = arrays.estimate[start:stop]
            score = _score(estimate[:, 0], estimate[:, 1], self.vx[start:stop], self.beta[start:stop])
            worst = max(worst, score)
            if trial is not None:
                trial.report(worst, step)
                if worst >= DIVERGED_SCORE or trial.should_prune():
                    raise self.pruned_error()
        return score if held_out else worst


def tune(log, vehicle_file: VehicleFile, until: float | None = None, trials: int = DEFAULT_TRIALS, seed: int = 0,
         friction: str | None = None, progress=None, checks: str = DEFAULT_CHECKS, offsets=None) -> TuneResult:  # fmt: skip
    """Choose every tunable estimator's settings on ``t < until`` of ``log`` (default: the whole log); see the module docstring.

    ``friction``: ``known`` or ``estimate`` (default: as `vestim estimate` would,
    :data:`~vestim.estimators.friction.LOG_FRICTION_DEFAULT`); the estimators are tuned as they will run, with ``offsets`` (an
    OffsetTracking) on the signals less the sensor offsets learnt online.  ``progress(done, total)`` is
    called after each trial.  The log is cut at ``until`` before anything else reads it (the
    consistency checks of ``checks``, the held samples' limits and first values), so nothing
    after ``until`` enters.  A log without a reference vx and vy, an ``until`` outside the log,
    too few samples or ``trials`` < 1 give a one-line :class:`InputError`.
    """
    import optuna

    started = time.perf_counter()
    columns = log.columns
    if "vx" not in columns or "vy" not in columns:
        raise InputError(f"{shown(log.source)}: tuning needs a reference 'vx' and 'vy' in the log (map them in a column map)")
    t = columns["t"]
    if until is not None and not (t[0] < until <= t[-1]):
        raise InputError(f"{shown(log.source)}: --until {until:g} s must lie inside the log ({t[0]:g} .. {t[-1]:g} s)")
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise InputError(f"the number of trials must be an integer >= 1, got {trials!r}")
    part = np.ones(t.size, dtype=bool) if until is None else t < until
    log = dataclasses.replace(log, columns={name: values[part] for name, values in columns.items()})  # the tuning part only, from here on
    columns, t = log.columns, log.columns["t"]
    reference = (columns["vx"], np.arctan2(columns["vy"], columns["vx"]))
    usable = np.isfinite(reference[0]) & np.isfinite(reference[1])
    if np.count_nonzero(usable) < MIN_TUNE_SAMPLES or not usable.all():
        raise InputError(
            f"{shown(log.source)}: the tuning part needs at least {MIN_TUNE_SAMPLES} samples, every one with a finite reference vx and vy "
            f"(it has {t.size}, {np.count_nonzero(~usable)} without)"
        )  # fmt: skip
    vehicle = vehicle_file.vehicle
    check_consistency(log, vehicle, checks)
    rows, _ = measurements_from_log(log, vehicle)
    times, rows = np.ascontiguousarray(t), np.ascontiguousarray(rows)
    remove_offsets(vehicle, offsets, times, rows)
    settings = adaptation_for(LOG_FRICTION_DEFAULT if friction is None else friction, vehicle_file.friction)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    chosen, results = {}, []
    candidates = [estimator for estimator in estimators("estimator") if estimator.tunable]
    kinds = list(dict.fromkeys(estimator.options_type for estimator in candidates))
    total = trials * len(kinds)
    for index, kind in enumerate(kinds):
        estimator = next(e for e in candidates if e.options_type is kind)
        objective = _Objective(estimator, vehicle, times, rows, reference, settings if estimator.adapts_friction else None, optuna.TrialPruned)
        start = estimator.pick_options(*vehicle_file.options()) or estimator.defaults
        before = objective.run(start)
        sampler = optuna.samplers.TPESampler(seed=seed + index)
        study = optuna.create_study(direction="minimize", sampler=sampler, pruner=optuna.pruners.MedianPruner(n_startup_trials=PRUNE_STARTUP_TRIALS))
        study.enqueue_trial(estimator.search.start(vehicle, start), skip_if_exists=True)

        def trial_score(trial, estimator=estimator, objective=objective):
            return objective.run(estimator.search.options(vehicle, trial.suggest_float, start), trial)

        done = index * trials
        study.optimize(trial_score, n_trials=trials, callbacks=[(lambda _study, _trial, base=done: progress(base + len(_study.trials), total))] if progress else [])
        complete = [trial for trial in study.trials if trial.state == optuna.trial.TrialState.COMPLETE]
        finalists = sorted((trial for trial in complete if trial.value < before), key=lambda trial: trial.value)[:FINALISTS]
        held_out_before = objective.run(start, held_out=True)
        options, after, held_out_after = start, before, held_out_before
        scored = []  # (worst of all blocks, held-out score, search score, settings) of each finalist
        for trial in finalists:
            candidate = estimator.search.options(vehicle, lambda name, *_, trial=trial, **__: trial.params[name], start)
            held_out = objective.run(candidate, held_out=True)
            scored.append((max(held_out, trial.value), held_out, trial.value, candidate))
        if scored:  # the worst of all blocks, the held-out one too, picks among the search's best; the held-out block gates it
            _, held_out_after, searched, candidate = min(scored, key=lambda entry: entry[0])
            if held_out_after < held_out_before:
                options, after = candidate, searched
        kept = options is start
        pruned = sum(trial.state == optuna.trial.TrialState.PRUNED for trial in study.trials)
        chosen[TABLES[kind]] = options
        results.append(Tuned(estimator.name, TABLES[kind], before, after, options, len(study.trials), pruned, held_out_before, held_out_after, kept))
    tuned_file = replace(vehicle_file, gains=chosen.get("observer", vehicle_file.gains), filter=chosen.get("filter", vehicle_file.filter))
    return TuneResult(tuned_file, tuple(results), float(t[-1]) if until is None else float(until), int(times.size), time.perf_counter() - started)
