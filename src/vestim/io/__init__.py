"""Files in and out; may import the base modules only (errors, checks, layout, constants).

- :mod:`vestim.io.files`: output files written atomically;
- :mod:`vestim.io.columns`: column maps (names, units, signs of a foreign log);
- :mod:`vestim.io.readers`: raw tables from CSV, Parquet, MF4/MDF and signal folders;
- :mod:`vestim.io.logs`: the :class:`~vestim.io.logs.Log` type, ``read_log``, ``check_log``;
- :mod:`vestim.io.log_checks`: unit and sign checks of a log against the vehicle.
"""
