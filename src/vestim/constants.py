"""Physical constants and the defaults that several parts of vestim share, each named once."""

#: vestim's version (the package's, read by pyproject.toml; recorded in every output's manifest).
VERSION = "0.2.0"

#: Standard gravity [m/s^2].
GRAVITY = 9.80665
#: The paper's integration step [s] (section 4.2): the default plant step of `vestim run`.
PAPER_STEP = 5e-6
#: The coarse plant step [s] of the studies that run many simulations (compare, sweep,
#: reliability, stability trials): RK4 at 0.1 ms gives the paper's errors to 3 digits.
COARSE_STEP = 1e-4
#: Spacing of a simulation's recorded rows [s]: the 1 kHz sensor rate the estimators read.
RECORD_INTERVAL = 1e-3
#: Start of the error window of a scenario [s]: the observer's initial transient is not scored.
SCORE_FROM = 2.0
