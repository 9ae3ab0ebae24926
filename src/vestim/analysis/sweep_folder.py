"""A sweep's output folder between runs: its part files, keyed by run index, and the settings ``--resume`` checks.

Finished runs go to small Parquet part files under ``OUT/parts/``, each named by the
smallest run index it holds (:data:`PART_NAME`), so a resumed sweep computes exactly the
runs whose parts are missing and never writes over another part.  A part that cannot be
read is removed with a warning and its runs are computed again.  What the runs are made
with is recorded in ``OUT/resume.json`` (:func:`resume_settings`, compared by
:func:`vestim.analysis.cluster.check_resume_settings`).
"""

from __future__ import annotations

import hashlib
import warnings
from pathlib import Path

from vestim.analysis.cluster import digest
from vestim.errors import VestimWarning, shown
from vestim.io.files import write_table

#: A part file's name, from the smallest run index it holds: parts never share a name, however many there are or go missing.
PART_NAME = "part-{:09d}.parquet"
#: The part files under ``OUT/parts`` (the older ones, numbered by count, too).
PART_GLOB = "part-*.parquet"
#: The columns a part file must have to be read as one.
PART_KEYS = ("run", "seed")


def _read_part(path: Path):
    """The rows of one part file, or None (with a one-line warning, the file removed) when it cannot be read: its runs are then computed again."""
    import pandas as pd
    import pyarrow

    try:
        rows = pd.read_parquet(path)
        missing = [key for key in PART_KEYS if key not in rows]
        if missing:
            raise ValueError(f"no column '{missing[0]}'")
    except (OSError, ValueError, pyarrow.ArrowException) as error:
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        warnings.warn(f"{shown(path)}: a damaged part file ({shown(reason)}): removed, its runs are computed again", VestimWarning, stacklevel=3)
        path.unlink(missing_ok=True)
        return None
    return rows


def read_parts(parts: Path):
    """Every readable part file under ``parts`` as one DataFrame (empty without any)."""
    import pandas as pd

    tables = [rows for rows in (_read_part(path) for path in sorted(parts.glob(PART_GLOB))) if rows is not None]
    return pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()


def write_part(parts: Path, rows: list) -> None:
    """Write finished ``rows`` as a part file named by their smallest run index (:data:`PART_NAME`)."""
    import pandas as pd

    write_table(parts / PART_NAME.format(min(row["run"] for row in rows)), pd.DataFrame(rows))


def resume_settings(scenario, seed: int, dt: float, observer: str, made_with: dict) -> dict:
    """What a sweep's runs are made with, as ``--resume`` compares them (the number of runs aside: a resume may add runs).

    Parameters
    ----------
    scenario : Scenario
        By its name, its input table and what its observer knows (a digest).
    seed : int
        The root seed.
    dt : float
        The plant step [s].
    observer : str
        The estimator's name.
    made_with : dict
        ``vehicle``, ``gains``, ``spread`` (its quantities), ``friction`` (the adaptation, None
        for the friction known) and ``tuning`` (the Kalman filters'): each by its digest.
    """
    observer_side = (scenario.duration, scenario.truth_initial, scenario.observer_initial, scenario.observer_friction, scenario.observer_told_friction,
                     scenario.observer_vehicle(made_with["vehicle"]))  # fmt: skip
    inputs = hashlib.sha256(scenario.input_table().tobytes()).hexdigest()
    friction = made_with["friction"]
    return {
        "scenario": scenario.name, "scenario_content": digest((inputs, observer_side)), "vehicle": digest(made_with["vehicle"]),
        "gains": digest(made_with["gains"]), "spread": digest(made_with["spread"]), "seed": seed, "dt": dt, "observer": observer,
        "friction": "known" if friction is None else digest(friction), "tuning": digest(made_with["tuning"]),
    }  # fmt: skip


__all__ = ["PART_GLOB", "PART_KEYS", "PART_NAME", "read_parts", "resume_settings", "write_part"]
