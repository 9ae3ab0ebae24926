"""The one builder of measurement rows: signal columns (a simulation's or a log's) in, kernel rows out.

Every estimator reads one row per sample in the layout ``M_*`` of :mod:`vestim.layout`.
Missing samples (NaN, e.g. an empty cell of a log or a sensor model's dropout) are held:
a signal's last valid value, or its first valid value before it appears; the per-sample
``status`` says which signals were held (``held:ax+omega_fl``).  Friction columns absent
from the signals take the vehicle's nominal friction.
"""

from __future__ import annotations

import numpy as np

from vestim.errors import InputError
from vestim.layout import M_AX, M_AY, M_MU, M_OMEGA, M_STEER, M_YAW_RATE, MEASUREMENT_SIZE, per_wheel

#: Measurement-row column of each signal, in the order signals are checked.
SIGNAL_COLUMNS = {
    "ax": M_AX, "ay": M_AY, "yaw_rate": M_YAW_RATE, "steer": M_STEER,
    **{name: M_OMEGA + index for index, name in enumerate(per_wheel("omega"))},
    **{name: M_MU + index for index, name in enumerate(per_wheel("mu"))},
}  # fmt: skip
#: Status of a sample with nothing held.
OK = "ok"


def held(values: np.ndarray) -> np.ndarray:
    """Forward-fill NaNs with the last valid value; leading NaNs take the first valid value (a copy)."""
    valid = np.isfinite(values)
    index = np.where(valid, np.arange(values.size), 0)
    np.maximum.accumulate(index, out=index)
    filled = values[index]
    first = np.flatnonzero(valid)[0]
    filled[:first] = values[first]
    return filled


def _held_status(missing: dict, count: int, source: str, max_missing: float):
    """The per-sample status of the held signals; refuses more than ``max_missing`` of the samples held."""
    import pandas as pd

    codes = np.zeros(count, dtype=np.int32)
    labels = {OK: 0}
    if missing:
        any_missing = np.zeros(count, dtype=bool)
        for absent in missing.values():
            any_missing |= absent
        fraction = float(any_missing.mean())
        if fraction > max_missing:
            worst = max(missing, key=lambda signal: missing[signal].sum())
            raise InputError(f"{source}: {100 * fraction:.1f}% of the samples miss a measurement (limit {100 * max_missing:g}%; most in '{worst}')")
        for row in np.flatnonzero(any_missing):
            label = "held:" + "+".join(signal for signal, absent in missing.items() if absent[row])
            codes[row] = labels.setdefault(label, len(labels))
    return pd.Categorical.from_codes(codes, categories=list(labels))


class HeldSignals:
    """Signal columns ready for the estimators: missing samples held, friction scaled; rows made a chunk at a time.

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
            chunk = values if np.isscalar(values) else values[start:stop]
            rows[:, column] = self.friction_scale * chunk if friction else chunk
        return rows


def held_signals(signals: dict, source: str = "measurements", friction_scale: float = 1.0, nominal_mu: float = 1.0, max_missing: float = 1.0) -> HeldSignals:
    """The signals of :func:`measurement_rows`, checked and held, before they become rows (parameters as there)."""
    count = signals["t"].size if "t" in signals else len(next(iter(signals.values())))
    columns, missing = {}, {}
    for signal, column in SIGNAL_COLUMNS.items():
        if signal not in signals:
            if signal.startswith("mu_"):
                columns[column] = (float(nominal_mu), False)  # unscaled
                continue
            raise InputError(f"{source}: missing column '{signal}'")
        values = signals[signal]
        absent = ~np.isfinite(values)
        if absent.any():
            if absent.all():
                raise InputError(f"{source}: column '{signal}' has no valid sample")
            missing[signal] = absent
            values = held(values)
        columns[column] = (values, signal.startswith("mu_"))
    return HeldSignals(columns, count, _held_status(missing, count, source, max_missing), friction_scale)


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


__all__ = ["OK", "SIGNAL_COLUMNS", "HeldSignals", "combined_status", "held", "held_signals", "measurement_rows"]
