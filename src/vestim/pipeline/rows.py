"""The one builder of measurement rows: signal columns (a simulation's or a log's) in, kernel rows out.

Every estimator reads one row per sample in the layout ``M_*`` of :mod:`vestim.layout`.
Missing samples (NaN, e.g. an empty cell of a log or a sensor model's dropout) are held:
a signal's last valid value, or its first valid value before it appears; the per-sample
``status`` says which signals were held (``held:ax+omega_fl``).  Friction columns absent
from the signals take the vehicle's nominal friction.
"""

from __future__ import annotations

import numpy as np

from vestim.errors import InputError, shown
from vestim.layout import M_AX, M_AY, M_MU, M_OMEGA, M_STEER, M_YAW_RATE, MEASUREMENT_SIZE, per_wheel

#: Measurement-row column of each signal, in the order signals are checked.
SIGNAL_COLUMNS = {
    "ax": M_AX, "ay": M_AY, "yaw_rate": M_YAW_RATE, "steer": M_STEER,
    **{name: M_OMEGA + index for index, name in enumerate(per_wheel("omega"))},
    **{name: M_MU + index for index, name in enumerate(per_wheel("mu"))},
}  # fmt: skip
#: Status of a sample with nothing held.
OK = "ok"


def held(values: np.ndarray, before: float | None = None) -> np.ndarray:
    """Forward-fill NaNs with the last valid value (a copy); leading NaNs take ``before``, by default the first valid value."""
    valid = np.isfinite(values)
    index = np.where(valid, np.arange(values.size), 0)
    np.maximum.accumulate(index, out=index)
    filled = values[index]
    found = np.flatnonzero(valid)
    first = found[0] if found.size else values.size
    filled[:first] = values[first] if before is None else before
    return filled


def check_max_missing(max_missing: float) -> None:
    """Refuse a ``max_missing`` that is not a fraction in [0, 1] (one line)."""
    if not 0.0 <= max_missing <= 1.0:
        raise InputError(f"max_missing must be a fraction in [0, 1], got {max_missing!r}")


def check_missing(missing_counts: dict, any_missing: int, count: int, source: str, max_missing: float) -> None:
    """Refuse a log where more than ``max_missing`` of the ``count`` samples miss a measurement.

    ``missing_counts``: signal -> its missing samples; ``any_missing``: the samples that miss one or more.
    """
    fraction = any_missing / count if count else 0.0
    if fraction > max_missing:
        worst = max(missing_counts, key=missing_counts.get)
        raise InputError(f"{shown(source)}: {100 * fraction:.1f}% of the samples miss a measurement (limit {100 * max_missing:g}%; most in '{worst}')")


def _held_status(missing: dict, count: int):
    """The per-sample status of the held signals (``missing``: signal -> the samples it misses)."""
    import pandas as pd

    codes = np.zeros(count, dtype=np.int32)
    labels = {OK: 0}
    if missing:
        any_missing = np.zeros(count, dtype=bool)
        for absent in missing.values():
            any_missing |= absent
        for row in np.flatnonzero(any_missing):
            label = "held:" + "+".join(signal for signal, absent in missing.items() if absent[row])
            codes[row] = labels.setdefault(label, len(labels))
    return pd.Categorical.from_codes(codes, categories=list(labels))


class HeldSignals:
    """Signal columns ready for the estimators: missing samples held, friction scaled; rows made a part at a time.

    Built by :func:`held_signals`; ``rows(start, stop)`` gives the measurement rows of samples
    ``start .. stop - 1``, so a long log never needs its whole (n, MEASUREMENT_SIZE) matrix.
    """

    def __init__(self, columns: dict, count: int, status, friction_scale: float):
        self.columns = columns  # measurement-row column -> (values (n,) or a number, is friction)
        self.count = count
        self.status = status  # pandas.Categorical[n]: "ok" or "held:<signals>"
        self.friction_scale = friction_scale

    def rows(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Measurement rows (stop - start, MEASUREMENT_SIZE) of samples ``start .. stop - 1``."""
        stop = self.count if stop is None else stop
        rows = np.empty((stop - start, MEASUREMENT_SIZE))
        for column, (values, friction) in self.columns.items():
            segment = values if np.isscalar(values) else values[start:stop]
            rows[:, column] = self.friction_scale * segment if friction else segment
        return rows


class SignalHolder:
    """Holds the missing samples of a log given a part at a time (:meth:`part`): each signal's last valid value carries over.

    ``first_valid``: each present signal's first valid value in the whole log (what its samples
    before that take), as :meth:`vestim.pipeline.log_stream.LogScan` finds it.  The parts'
    :class:`HeldSignals` are those of the whole log, cut.
    """

    def __init__(self, first_valid: dict, source: str = "measurements", friction_scale: float = 1.0, nominal_mu: float = 1.0):
        for signal in SIGNAL_COLUMNS:
            if signal in first_valid and not np.isfinite(first_valid[signal]):
                raise InputError(f"{shown(source)}: column '{signal}' has no valid sample")
        self._last = dict(first_valid)
        self._source, self._friction_scale, self._nominal_mu = source, friction_scale, nominal_mu

    def part(self, signals: dict) -> HeldSignals:
        """The held signals of the next part (name -> array; a signal the log lacks must lack in every part)."""
        count = signals["t"].size if "t" in signals else len(next(iter(signals.values())))
        columns, missing = {}, {}
        for signal, column in SIGNAL_COLUMNS.items():
            if signal not in signals:
                if signal.startswith("mu_"):
                    columns[column] = (float(self._nominal_mu), False)  # unscaled
                    continue
                raise InputError(f"{shown(self._source)}: missing column '{signal}'")
            values = signals[signal]
            absent = ~np.isfinite(values)
            if absent.any():
                missing[signal] = absent
                valid = np.flatnonzero(~absent)
                values = held(values, self._last[signal])
                if valid.size:
                    self._last[signal] = float(values[valid[-1]])
            elif count:
                self._last[signal] = float(values[-1])
            columns[column] = (values, signal.startswith("mu_"))
        return HeldSignals(columns, count, _held_status(missing, count), self._friction_scale)


def first_valid_values(signals: dict) -> dict:
    """Each signal's first finite value (NaN for a signal without one)."""
    found = {}
    for signal in SIGNAL_COLUMNS:
        if signal in signals:
            valid = np.flatnonzero(np.isfinite(signals[signal]))
            found[signal] = float(signals[signal][valid[0]]) if valid.size else float("nan")
    return found


def held_signals(signals: dict, source: str = "measurements", friction_scale: float = 1.0, nominal_mu: float = 1.0, max_missing: float = 1.0) -> HeldSignals:
    """The signals of :func:`measurement_rows`, checked and held, before they become rows (parameters as there)."""
    count = signals["t"].size if "t" in signals else len(next(iter(signals.values())))
    absent = {signal: ~np.isfinite(signals[signal]) for signal in SIGNAL_COLUMNS if signal in signals}
    any_missing = np.zeros(count, dtype=bool)
    for mask in absent.values():
        any_missing |= mask
    holder = SignalHolder(first_valid_values(signals), source, friction_scale, nominal_mu)  # refuses a signal without a valid sample
    check_missing({signal: int(mask.sum()) for signal, mask in absent.items()}, int(any_missing.sum()), count, source, max_missing)
    return holder.part(signals)


def measurement_rows(signals: dict, source: str = "measurements", friction_scale: float = 1.0, nominal_mu: float = 1.0, max_missing: float = 1.0):
    """Measurement rows (n, MEASUREMENT_SIZE) from signal columns, and the status of each sample.

    Parameters
    ----------
    signals : mapping of signal name to float array (n,)
        ``ax, ay, yaw_rate, steer, omega_*`` and, optionally, ``mu_*`` (other columns are ignored).
    source : str
        Names the data in error messages (a log's path).
    friction_scale : float
        Factor on the friction columns: what the estimators are told of the road (a scenario's
        observer friction); a missing friction column gives ``nominal_mu`` unscaled.
    nominal_mu : float
        Friction of a missing ``mu_*`` column (the vehicle's nominal friction).
    max_missing : float
        Largest fraction of samples that may miss a measurement (held); beyond it an
        :class:`InputError`.

    Returns
    -------
    rows : float64[n, MEASUREMENT_SIZE]
    status : pandas.Categorical[n]
        ``"ok"`` or ``"held:<signals>"``.
    """
    prepared = held_signals(signals, source, friction_scale, nominal_mu, max_missing)
    return prepared.rows(), prepared.status


def _any_not_ok(status) -> bool:
    """True if a status (a pandas.Categorical or an array of labels) has a sample other than ``ok``, without a string per sample."""
    categories = getattr(status, "categories", None)
    if categories is None:
        return bool(np.any(np.asarray(status) != OK))
    if OK not in categories:
        return len(status) > 0
    return bool(np.any(status.codes != categories.get_loc(OK)))  # a missing label (code -1) is not ok either


def combined_status(held_status, guarded):
    """Per-sample status from the held signals (``held:...``) and an estimator's guard, joined by ``+``."""
    import pandas as pd

    if not _any_not_ok(guarded):
        return held_status
    if not _any_not_ok(held_status):
        return guarded
    labels = [
        h if g == OK else g if h == OK else f"{h}+{g}"
        for h, g in zip(np.asarray(held_status, dtype=object), np.asarray(guarded, dtype=object))
    ]
    return pd.Categorical(labels)


__all__ = [
    "OK", "SIGNAL_COLUMNS", "HeldSignals", "SignalHolder", "check_max_missing", "check_missing", "combined_status", "first_valid_values", "held", "held_signals",
    "measurement_rows",
]  # fmt: skip
