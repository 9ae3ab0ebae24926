/*
 * The part of vestim's FMU wrappers that does not depend on the FMI version (written for
 * vestim's FMU export): the instance's values and mode, the value-reference table lookup,
 * the mode checks, getting and setting the variables and the step.  fmi2_wrapper.c and
 * fmi3_wrapper.c include it; it knows no FMI type.
 *
 * The wrapper that includes it gives:
 *   - an instance struct whose FIRST member is a vestim_fmu_core (so a pointer to the
 *     instance converts to one to its core and back, NULL staying NULL);
 *   - vestim_fmu_log(core, result, function, text): hands one reported line ("function:
 *     text", result VESTIM_FMU_WARNING or VESTIM_FMU_ERROR) to the environment's logger;
 *   - the mapping of a vestim_fmu_result to its FMI status code.
 *
 * Value references are unsigned int (fmi2ValueReference is, and fmi3ValueReference, a
 * uint32_t, is on the supported platforms); Integer / Int32 values are int.
 */

#ifndef VESTIM_FMU_CORE_H
#define VESTIM_FMU_CORE_H

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "vestim_fmu_table.h"

/* FMI 3.0's independent variable time (Float64, got only): the value reference after the status. */
#define VESTIM_FMU_TIME_VR (VESTIM_FMU_STATUS_VR + 1u)

#if defined __GNUC__
#define VESTIM_FMU_PRINTF __attribute__((format(printf, 4, 5)))
#else
#define VESTIM_FMU_PRINTF
#endif

typedef enum { MODE_INSTANTIATED, MODE_INITIALIZATION, MODE_STEP, MODE_TERMINATED } vestim_fmu_mode;

#define ANY_MODE ((1u << MODE_INSTANTIATED) | (1u << MODE_INITIALIZATION) | (1u << MODE_STEP) | (1u << MODE_TERMINATED))
#define SETTABLE ((1u << MODE_INSTANTIATED) | (1u << MODE_INITIALIZATION) | (1u << MODE_STEP))

/* What a core function did; the wrapper maps it to its FMI status. */
typedef enum { VESTIM_FMU_OK, VESTIM_FMU_WARNING, VESTIM_FMU_ERROR } vestim_fmu_result;

typedef struct {
    vestim_fmu_mode mode;
    int initialized;              /* the estimator's init ran: its state holds the parameters in use */
    int started;                  /* a step was accepted */
    double last_time;             /* t of the last accepted step */
    double time;                  /* t + h of the last step */
    vestim_measurement inputs;
    vestim_estimate outputs;
    int status;
    vestim_fmu_parameters parameters; /* what init starts from */
    vestim_fmu_state state;
} vestim_fmu_core;

/* Given by the wrapper: passes "function: text" to the environment's logger (if it gave one). */
static void vestim_fmu_log(const vestim_fmu_core *core, vestim_fmu_result result, const char *function, const char *text);

static void log_error(const vestim_fmu_core *core, vestim_fmu_result result, const char *function, const char *format, ...) VESTIM_FMU_PRINTF;

/* Reports one line through the wrapper's logger (nothing without an instance). */
static void log_error(const vestim_fmu_core *core, vestim_fmu_result result, const char *function, const char *format, ...)
{
    char text[400];
    va_list arguments;
    if (core == NULL) {
        return;
    }
    va_start(arguments, format);
    vsnprintf(text, sizeof text, format, arguments);
    va_end(arguments);
    vestim_fmu_log(core, result, function, text);
}

/* Inputs at their start values, outputs 0, parameters at their start values, not initialized. */
static void set_start_values(vestim_fmu_core *core)
{
    size_t vr;
    memset(&core->inputs, 0, sizeof core->inputs);
    memset(&core->outputs, 0, sizeof core->outputs);
    memset(&core->state, 0, sizeof core->state);
    core->parameters = VESTIM_FMU_DEFAULT_PARAMETERS;
    for (vr = 0; vr < VESTIM_FMU_REAL_COUNT; vr++) {
        const vestim_fmu_real *entry = &vestim_fmu_reals[vr];
        if (entry->kind == VESTIM_FMU_INPUT) {
            *(double *)(void *)((char *)&core->inputs + entry->offset) = entry->start;
        } else if (entry->kind == VESTIM_FMU_PARAMETER) {
            *(double *)(void *)((char *)&core->parameters + entry->offset) = entry->start;
        }
    }
    core->status = 0;
    core->initialized = 0;
    core->started = 0;
    core->last_time = 0.0;
    core->time = 0.0;
    core->mode = MODE_INSTANTIATED;
}

/* Where the Real (Float64) of value reference vr lives; NULL if vr is no Real. */
static double *real_slot(vestim_fmu_core *core, unsigned int vr)
{
    const vestim_fmu_real *entry;
    char *base;
    if (vr >= VESTIM_FMU_REAL_COUNT) {
        return NULL;
    }
    entry = &vestim_fmu_reals[vr];
    if (entry->kind == VESTIM_FMU_INPUT) {
        base = (char *)&core->inputs;
    } else if (entry->kind == VESTIM_FMU_OUTPUT) {
        base = (char *)&core->outputs;
    } else {
        base = core->initialized ? (char *)&core->state.parameters : (char *)&core->parameters;
    }
    return (double *)(void *)(base + entry->offset);
}

/* Whether the call may go on: an instance, in one of the modes allowed (a bit set of 1 << mode). */
static int allowed(vestim_fmu_core *core, const char *function, unsigned modes)
{
    if (core == NULL) {
        return 0;
    }
    if (!(modes & (1u << core->mode))) {
        log_error(core, VESTIM_FMU_ERROR, function, "not allowed in this state of the FMU");
        return 0;
    }
    return 1;
}

/* Whether as many values as value references are given (every variable is a scalar). */
static int scalars(vestim_fmu_core *core, const char *function, size_t nvr, size_t nvalues)
{
    if (nvalues != nvr) {
        log_error(core, VESTIM_FMU_ERROR, function, "%zu values for %zu value references of scalars", nvalues, nvr);
        return 0;
    }
    return 1;
}

/* The error for a function this FMU does not provide (its capability flags say so). */
static vestim_fmu_result core_unsupported(vestim_fmu_core *core, const char *function)
{
    log_error(core, VESTIM_FMU_ERROR, function, "not supported by this co-simulation FMU");
    return VESTIM_FMU_ERROR;
}

/* The start time (before initialization). */
static vestim_fmu_result core_set_start_time(vestim_fmu_core *core, const char *function, double start_time)
{
    if (!allowed(core, function, 1u << MODE_INSTANTIATED)) {
        return VESTIM_FMU_ERROR;
    }
    core->time = start_time;
    return VESTIM_FMU_OK;
}

/* From mode from (the only one allowed) to mode to. */
static vestim_fmu_result core_switch(vestim_fmu_core *core, const char *function, vestim_fmu_mode from, vestim_fmu_mode to)
{
    if (!allowed(core, function, 1u << from)) {
        return VESTIM_FMU_ERROR;
    }
    core->mode = to;
    return VESTIM_FMU_OK;
}

/* Step mode (there is no event mode), the estimator's init run on the parameters set. */
static vestim_fmu_result core_exit_initialization(vestim_fmu_core *core, const char *function)
{
    if (core_switch(core, function, MODE_INITIALIZATION, MODE_STEP) != VESTIM_FMU_OK) {
        return VESTIM_FMU_ERROR;
    }
    VESTIM_FMU_INIT(&core->state, &core->parameters, NULL);
    core->initialized = 1;
    return VESTIM_FMU_OK;
}

static vestim_fmu_result core_reset(vestim_fmu_core *core, const char *function)
{
    if (!allowed(core, function, ANY_MODE)) {
        return VESTIM_FMU_ERROR;
    }
    set_start_values(core);
    return VESTIM_FMU_OK;
}

/* The Reals (type: the FMI name of the type) of value references vr; with_time: VESTIM_FMU_TIME_VR is time. */
static vestim_fmu_result core_get_reals(vestim_fmu_core *core, const char *function, const char *type, int with_time, const unsigned int vr[],
                                        size_t nvr, double value[], size_t nvalues)
{
    size_t i;
    if (!allowed(core, function, ANY_MODE) || !scalars(core, function, nvr, nvalues)) {
        return VESTIM_FMU_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        const double *slot = with_time && vr[i] == VESTIM_FMU_TIME_VR ? &core->time : real_slot(core, vr[i]);
        if (slot == NULL) {
            log_error(core, VESTIM_FMU_ERROR, function, "no %s variable has value reference %u", type, vr[i]);
            return VESTIM_FMU_ERROR;
        }
        value[i] = *slot;
    }
    return VESTIM_FMU_OK;
}

/* Sets inputs and parameters (a parameter only to a finite value). */
static vestim_fmu_result core_set_reals(vestim_fmu_core *core, const char *function, const unsigned int vr[], size_t nvr, const double value[],
                                        size_t nvalues)
{
    size_t i;
    if (!allowed(core, function, SETTABLE) || !scalars(core, function, nvr, nvalues)) {
        return VESTIM_FMU_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        double *slot = real_slot(core, vr[i]);
        if (slot == NULL || vestim_fmu_reals[vr[i]].kind == VESTIM_FMU_OUTPUT) {
            log_error(core, VESTIM_FMU_ERROR, function, "no input or parameter has value reference %u", vr[i]);
            return VESTIM_FMU_ERROR;
        }
        if (vestim_fmu_reals[vr[i]].kind == VESTIM_FMU_PARAMETER && !isfinite(value[i])) {
            log_error(core, VESTIM_FMU_ERROR, function, "parameter %s must be finite, got %g", vestim_fmu_reals[vr[i]].name, value[i]);
            return VESTIM_FMU_ERROR;
        }
        *slot = value[i];
    }
    return VESTIM_FMU_OK;
}

/* The one Integer (Int32) variable, status (type: the FMI name of the type). */
static vestim_fmu_result core_get_status(vestim_fmu_core *core, const char *function, const char *type, const unsigned int vr[], size_t nvr,
                                         int value[], size_t nvalues)
{
    size_t i;
    if (!allowed(core, function, ANY_MODE) || !scalars(core, function, nvr, nvalues)) {
        return VESTIM_FMU_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] != VESTIM_FMU_STATUS_VR) {
            log_error(core, VESTIM_FMU_ERROR, function, "no %s variable has value reference %u", type, vr[i]);
            return VESTIM_FMU_ERROR;
        }
        value[i] = core->status;
    }
    return VESTIM_FMU_OK;
}

/* The setters and getters of types this FMU has no variable of: fine for no value reference. */
static vestim_fmu_result core_no_variables(vestim_fmu_core *core, const char *function, size_t nvr, const unsigned int vr[])
{
    if (!allowed(core, function, ANY_MODE)) {
        return VESTIM_FMU_ERROR;
    }
    if (nvr > 0) {
        log_error(core, VESTIM_FMU_ERROR, function, "no variable of this type can be set or got (value reference %u)", vr[0]);
        return VESTIM_FMU_ERROR;
    }
    return VESTIM_FMU_OK;
}

/*
 * One estimator step on the inputs set for time t, dt the time since the last accepted step's
 * t; the time becomes t + h.  A rejected step changes only the status: VESTIM_FMU_WARNING.
 */
static vestim_fmu_result core_do_step(vestim_fmu_core *core, const char *function, double t, double h)
{
    vestim_estimate estimate;
    double dt;
    int status;
    if (!allowed(core, function, 1u << MODE_STEP)) {
        return VESTIM_FMU_ERROR;
    }
    /* the first step's dt is ignored by the estimator: give it the step size, a valid one */
    dt = core->started ? t - core->last_time : h;
    estimate = core->outputs;
    status = VESTIM_FMU_STEP(&core->state, &core->inputs, dt, &estimate);
    core->status = status;
    core->time = t + h;
    if (status == VESTIM_STATUS_REJECTED) {
        log_error(core, VESTIM_FMU_WARNING, function, "sample at t = %.17g s rejected: dt = %g s since the last accepted one is not > 0", t, dt);
        return VESTIM_FMU_WARNING;
    }
    core->outputs = estimate;
    core->last_time = t;
    core->started = 1;
    return VESTIM_FMU_OK;
}

#endif /* VESTIM_FMU_CORE_H */
