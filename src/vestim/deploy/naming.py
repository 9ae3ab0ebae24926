"""Names and units of every parameter the exported C holds, from the kernels' layout constants.

The flat arrays (the vehicle's of :mod:`vestim.physics.model`, the tyres' of :mod:`vestim.physics.tyre`) and the
observer gains of :mod:`vestim.estimators.smo_equations` have their entries named here, from the layouts that place them;
a Kalman filter's matrices are named by their indices (``Q_density[0,0]``).
``tests/deploy/test_c_export.py`` checks that the blocks below cover every entry once.
"""

from __future__ import annotations

from vestim.estimators import smo_equations as smo
from vestim.layout import WHEELS, layout_blocks
from vestim.physics import model
from vestim.physics.tyre import TYRE_LAYOUT
from vestim.physics.uncertainty import UNCERTAINTY_KEYS, UNCERTAINTY_UNITS

#: (name, first entry, entries, unit) of the vehicle array: its layout's (vestim.physics.model.VEHICLE_LAYOUT).
VEHICLE_BLOCKS = layout_blocks(model.VEHICLE_LAYOUT)
#: (name, first entry, entries, unit) of the tyre array: its layout's (vestim.physics.tyre.TYRE_LAYOUT): Pacejka's
#: B, C, D (per unit nominal mu), E, then the combined-slip flag and its PAC2002 coefficients.
TYRE_BLOCKS = layout_blocks(TYRE_LAYOUT)
#: (name, first entry, entries, unit) of the SMO's gains: their layout's (vestim.estimators.smo_equations.GAIN_LAYOUT).
GAIN_BLOCKS = layout_blocks(smo.GAIN_LAYOUT)
#: (name, first entry, entries, unit) of the uncertainty model (vestim.physics.uncertainty.UncertaintyModel, its fields in order).
UNCERTAINTY_BLOCKS = tuple((name, index, 1, UNCERTAINTY_UNITS[name]) for index, name in enumerate(UNCERTAINTY_KEYS))
#: The named arrays and their blocks.
NAMED = {"vehicle": VEHICLE_BLOCKS, "tyre": TYRE_BLOCKS, "gains": GAIN_BLOCKS, "uncertainty": UNCERTAINTY_BLOCKS}


def entry_names(member: str, shape: tuple) -> list[tuple[str, str]]:
    """``(name, unit)`` of each flat entry of the parameters member ``member`` of ``shape``."""
    if member in NAMED:
        names = {}
        for name, first, count, unit in NAMED[member]:
            for offset in range(count):
                names[first + offset] = (f"{member}.{name}" + (f"_{WHEELS[offset]}" if count == 4 else ""), unit)
        return [names[index] for index in range(len(names))]
    if len(shape) == 2:
        return [(f"{member}[{row},{column}]", "-") for row in range(shape[0]) for column in range(shape[1])]
    if len(shape) == 1:
        return [(f"{member}[{index}]", "-") for index in range(shape[0])]
    return [(member, "-")]
