"""The streaming step of the exported C: the sequencing of the Python streaming classes, as C.

No physics here: what to do with a first sample, a held measurement, a skipped sample, a time
step that is not positive.  The arithmetic these call (the observer's update, the Kalman
cycle, the plausibility test and the guard) is translated from the kernels
(:mod:`vestim.deploy.translate`).  ``@NAME@`` is the estimator's name; the ``vestim_@NAME@_*``
kernels are the generated static functions.  The SMO's step is
:meth:`vestim.estimators.smo.SlidingModeObserver.step`; the Kalman filters' is
:meth:`vestim.estimators.streaming.KalmanStreaming.step`.
"""

#: ``initial_from_measurement``: vx from the mean wheel speed (``numpy.mean`` adds in order, then divides), vy = 0, r measured.
COMMON = """\
static void vestim_@NAME@_copy(double *target, const double *source, int count)
{
    for (int i = 0; i < count; i += 1) {
        target[i] = source[i];
    }
}

static void vestim_@NAME@_from_measurement(double *estimate, const double *row, double wheel_radius)
{
    estimate[0] = ((row[@M_OMEGA@] + row[@M_OMEGA@ + 1] + row[@M_OMEGA@ + 2] + row[@M_OMEGA@ + 3]) / 4.0) * wheel_radius;
    estimate[1] = 0.0;
    estimate[2] = row[@M_YAW_RATE@];
}

static void vestim_@NAME@_output(const double *x, const double *std, vestim_estimate *estimate)
{
    estimate->vx = x[0];
    estimate->vy = x[1];
    estimate->yaw_rate = x[2];
    estimate->beta = atan2(x[1], x[0]);
    estimate->vx_std = std[0];
    estimate->vy_std = std[1];
    estimate->yaw_rate_std = std[2];
    estimate->beta_std = std[3];
}

void vestim_@NAME@_init(vestim_@NAME@_state *state, const vestim_@NAME@_parameters *parameters, const double *initial)
{
    memset(state, 0, sizeof *state);
    state->parameters = *parameters;
@INIT@
    if (initial != NULL) {
        state->has_initial = 1;
        vestim_@NAME@_copy(state->initial, initial, 3);
    }
}
"""

SMO_STEP = """\
int vestim_@NAME@_step(vestim_@NAME@_state *state, const vestim_measurement *measurement, double dt, vestim_estimate *estimate)
{
    double row[VESTIM_MEASUREMENT_SIZE];
    int flags = 0;
@PACK@
    if (!state->started) {
        if (state->has_initial) {
            vestim_@NAME@_copy(state->@X@, state->initial, 3);
        } else {
            vestim_@NAME@_from_measurement(state->@X@, row, state->parameters.vehicle[@WHEEL_RADIUS@]);
            flags = vestim_@NAME@_guard(&state->parameters, state, row, row, 0.0);
        }
        state->started = 1;
    } else {
        if (!(dt > 0.0) || !isfinite(dt)) {
            return VESTIM_STATUS_REJECTED;
        }
        if (state->held_plausible) {
            flags = vestim_@NAME@_update(&state->parameters, state, state->held, state->held, dt);
        }
    }
    vestim_@NAME@_copy(state->held, row, VESTIM_MEASUREMENT_SIZE);
    state->held_plausible = vestim_@NAME@_plausible(&state->parameters, state, row, row, 0.0);
    if (!state->held_plausible) {
        flags |= VESTIM_STATUS_SKIPPED;
    }
    vestim_@NAME@_uncertainty(&state->parameters, state, row, row, dt);  /* the estimate's standard deviations (vestim.estimators.uncertainty) */
    vestim_@NAME@_output(state->@X@, state->std, estimate);
    return flags;
}
"""

KALMAN_STEP = """\
int vestim_@NAME@_step(vestim_@NAME@_state *state, const vestim_measurement *measurement, double dt, vestim_estimate *estimate)
{
    double row[VESTIM_MEASUREMENT_SIZE];
    int flags = 0;
@PACK@
    if (state->started && (!(dt > 0.0) || !isfinite(dt))) {
        return VESTIM_STATUS_REJECTED;
    }
    state->started = 1;
    if (!vestim_@NAME@_plausible(&state->parameters, state, row, row, 0.0)) {
        flags = VESTIM_STATUS_SKIPPED;  /* not used: the estimate and covariance are held */
        if (!state->has_x) {  /* nothing to hold yet: the defaults, with what is finite */
            double finite[VESTIM_MEASUREMENT_SIZE];
            for (int i = 0; i < VESTIM_MEASUREMENT_SIZE; i += 1) {  /* numpy.nan_to_num */
                finite[i] = isnan(row[i]) ? 0.0 : (isinf(row[i]) ? (row[i] > 0.0 ? DBL_MAX : -DBL_MAX) : row[i]);
            }
            for (int i = 0; i < 3; i += 1) {
                state->@X@[i] = state->has_initial ? state->initial[i] : 0.0;
            }
            flags |= vestim_@NAME@_guard(&state->parameters, state, finite, finite, 0.0);
            state->has_x = 1;
        }
        if (state->has_previous) {
            state->since_previous += dt;
        }
    } else {
        double step = 0.0;
        const double *previous = row;
        if (!state->has_previous) {
            if (!state->has_x) {
                if (state->has_initial) {
                    vestim_@NAME@_copy(state->@X@, state->initial, 3);
                } else {
                    vestim_@NAME@_from_measurement(state->@X@, row, state->parameters.vehicle[@WHEEL_RADIUS@]);
                }
                state->has_x = 1;
            }
        } else {
            step = state->since_previous + dt;
            previous = state->held;
        }
        flags = vestim_@NAME@_update(&state->parameters, state, previous, row, step);
        vestim_@NAME@_copy(state->held, row, VESTIM_MEASUREMENT_SIZE);
        state->has_previous = 1;
        state->since_previous = 0.0;
    }
    vestim_@NAME@_uncertainty(&state->parameters, state, row, row, dt);  /* the estimate's standard deviations (vestim.estimators.uncertainty) */
    vestim_@NAME@_output(state->@X@, state->std, estimate);
    return flags;
}
"""

HELPERS = """\
/* Python's max and min of two numbers: the first unless the second is strictly greater (smaller). */
static double vestim_max(double a, double b)
{
    return b > a ? b : a;
}

static double vestim_min(double a, double b)
{
    return b < a ? b : a;
}
"""
