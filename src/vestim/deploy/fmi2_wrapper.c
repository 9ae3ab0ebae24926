/*
 * FMI 2.0 co-simulation interface of a vestim estimator (written for vestim's FMU export).
 *
 * This file is the same for every estimator: what differs (the estimator's header, its
 * types and functions, the GUID and the value-reference table) comes from the generated
 * "vestim_fmu_table.h" beside it.
 *
 * Timing: fmi2DoStep(t, h) runs one estimator step on the inputs set for time t, with dt
 * the time since the previous accepted step's t (the first step's dt is ignored by the
 * estimator).  Its estimate is the output from t + h on: the outputs lag the inputs by one
 * communication step, and no output depends on an input directly.  Before the first step
 * the outputs are 0.  A step the estimator rejects (t did not advance) changes nothing but
 * the status output, which becomes VESTIM_STATUS_REJECTED (-1); fmi2DoStep then returns
 * fmi2Warning.
 */

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "vestim_fmu_table.h"

#if defined __GNUC__
#define VESTIM_FMU_PRINTF __attribute__((format(printf, 4, 5)))
#else
#define VESTIM_FMU_PRINTF
#endif

typedef enum { MODE_INSTANTIATED, MODE_INITIALIZATION, MODE_STEP, MODE_TERMINATED } vestim_fmu_mode;

typedef struct {
    fmi2CallbackFunctions callbacks;
    char *name;
    vestim_fmu_mode mode;
    int initialized;              /* the estimator's init ran: its state holds the parameters in use */
    int started;                  /* a step was accepted */
    double last_time;             /* t of the last accepted step */
    double time;                  /* t + h of the last step */
    vestim_measurement inputs;
    vestim_estimate outputs;
    fmi2Integer status;
    vestim_fmu_parameters parameters; /* what init starts from */
    vestim_fmu_state state;
} vestim_fmu_instance;

static void log_error(const vestim_fmu_instance *fmu, fmi2Status status, const char *function, const char *format, ...) VESTIM_FMU_PRINTF;

/* Reports one line through the environment's logger (if it gave one). */
static void log_error(const vestim_fmu_instance *fmu, fmi2Status status, const char *function, const char *format, ...)
{
    char text[400];
    va_list arguments;
    if (fmu == NULL || fmu->callbacks.logger == NULL) {
        return;
    }
    va_start(arguments, format);
    vsnprintf(text, sizeof text, format, arguments);
    va_end(arguments);
    fmu->callbacks.logger(fmu->callbacks.componentEnvironment, fmu->name, status, status == fmi2Warning ? "logWarning" : "logError",
                          "%s: %s", function, text);
}

/* Inputs at their start values, outputs 0, parameters at their start values, not initialized. */
static void set_start_values(vestim_fmu_instance *fmu)
{
    size_t vr;
    memset(&fmu->inputs, 0, sizeof fmu->inputs);
    memset(&fmu->outputs, 0, sizeof fmu->outputs);
    memset(&fmu->state, 0, sizeof fmu->state);
    fmu->parameters = VESTIM_FMU_DEFAULT_PARAMETERS;
    for (vr = 0; vr < VESTIM_FMU_REAL_COUNT; vr++) {
        const vestim_fmu_real *entry = &vestim_fmu_reals[vr];
        if (entry->kind == VESTIM_FMU_INPUT) {
            *(double *)(void *)((char *)&fmu->inputs + entry->offset) = entry->start;
        } else if (entry->kind == VESTIM_FMU_PARAMETER) {
            *(double *)(void *)((char *)&fmu->parameters + entry->offset) = entry->start;
        }
    }
    fmu->status = 0;
    fmu->initialized = 0;
    fmu->started = 0;
    fmu->last_time = 0.0;
    fmu->time = 0.0;
    fmu->mode = MODE_INSTANTIATED;
}

/* Where the Real of value reference vr lives; NULL if vr is no Real. */
static double *real_slot(vestim_fmu_instance *fmu, fmi2ValueReference vr)
{
    const vestim_fmu_real *entry;
    char *base;
    if (vr >= VESTIM_FMU_REAL_COUNT) {
        return NULL;
    }
    entry = &vestim_fmu_reals[vr];
    if (entry->kind == VESTIM_FMU_INPUT) {
        base = (char *)&fmu->inputs;
    } else if (entry->kind == VESTIM_FMU_OUTPUT) {
        base = (char *)&fmu->outputs;
    } else {
        base = fmu->initialized ? (char *)&fmu->state.parameters : (char *)&fmu->parameters;
    }
    return (double *)(void *)(base + entry->offset);
}

/* Whether the call may go on: an instance, in one of the modes allowed (a bit set of 1 << mode). */
static int allowed(vestim_fmu_instance *fmu, const char *function, unsigned modes)
{
    if (fmu == NULL) {
        return 0;
    }
    if (!(modes & (1u << fmu->mode))) {
        log_error(fmu, fmi2Error, function, "not allowed in this state of the FMU");
        return 0;
    }
    return 1;
}

#define ANY_MODE ((1u << MODE_INSTANTIATED) | (1u << MODE_INITIALIZATION) | (1u << MODE_STEP) | (1u << MODE_TERMINATED))
#define SETTABLE ((1u << MODE_INSTANTIATED) | (1u << MODE_INITIALIZATION) | (1u << MODE_STEP))

/* An error for a function this FMU does not provide (its capability flags say so). */
static fmi2Status unsupported(fmi2Component c, const char *function)
{
    log_error((vestim_fmu_instance *)c, fmi2Error, function, "not supported by this co-simulation FMU");
    return fmi2Error;
}

/* ---- common functions ---- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[])
{
    (void)loggingOn;
    (void)nCategories;
    (void)categories;
    return allowed((vestim_fmu_instance *)c, "fmi2SetDebugLogging", ANY_MODE) ? fmi2OK : fmi2Error;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID, fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean loggingOn)
{
    vestim_fmu_instance *fmu;
    const char *name = instanceName != NULL ? instanceName : "";
    (void)fmuResourceLocation;
    (void)visible;
    (void)loggingOn;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        return NULL;
    }
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, VESTIM_FMU_GUID) != 0) {
        if (functions->logger != NULL) {
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logError", "fmi2Instantiate: %s",
                              fmuType != fmi2CoSimulation ? "this FMU is for co-simulation only" : "the GUID is not this FMU's");
        }
        return NULL;
    }
    fmu = (vestim_fmu_instance *)functions->allocateMemory(1, sizeof *fmu);
    if (fmu == NULL) {
        return NULL;
    }
    fmu->callbacks = *functions;
    fmu->name = (char *)functions->allocateMemory(strlen(name) + 1, 1);
    if (fmu->name == NULL) {
        functions->freeMemory(fmu);
        return NULL;
    }
    memcpy(fmu->name, name, strlen(name) + 1);
    set_start_values(fmu);
    return fmu;
}

void fmi2FreeInstance(fmi2Component c)
{
    vestim_fmu_instance *fmu = (vestim_fmu_instance *)c;
    if (fmu == NULL) {
        return;
    }
    fmu->callbacks.freeMemory(fmu->name);
    fmu->callbacks.freeMemory(fmu);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    vestim_fmu_instance *fmu = (vestim_fmu_instance *)c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!allowed(fmu, "fmi2SetupExperiment", 1u << MODE_INSTANTIATED)) {
        return fmi2Error;
    }
    fmu->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    vestim_fmu_instance *fmu = (vestim_fmu_instance *)c;
    if (!allowed(fmu, "fmi2EnterInitializationMode", 1u << MODE_INSTANTIATED)) {
        return fmi2Error;
    }
    fmu->mode = MODE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    vestim_fmu_instance *fmu = (vestim_fmu_instance *)c;
    if (!allowed(fmu, "fmi2ExitInitializationMode", 1u << MODE_INITIALIZATION)) {
        return fmi2Error;
    }
    VESTIM_FMU_INIT(&fmu->state, &fmu->parameters, NULL);
    fmu->initialized = 1;
    fmu->mode = MODE_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    vestim_fmu_instance *fmu = (vestim_fmu_instance *)c;
    if (!allowed(fmu, "fmi2Terminate", 1u << MODE_STEP)) {
        return fmi2Error;
    }
    fmu->mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    vestim_fmu_instance *fmu = (vestim_fmu_instance *)c;
    if (!allowed(fmu, "fmi2Reset", ANY_MODE)) {
        return fmi2Error;
    }
    set_start_values(fmu);
    return fmi2OK;
}

/* ---- getting and setting values ---- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    vestim_fmu_instance *fmu = (vestim_fmu_instance *)c;
    size_t i;
    if (!allowed(fmu, "fmi2GetReal", ANY_MODE)) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        const double *slot = real_slot(fmu, vr[i]);
        if (slot == NULL) {
            log_error(fmu, fmi2Error, "fmi2GetReal", "no Real variable has value reference %u", vr[i]);
            return fmi2Error;
        }
        value[i] = *slot;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    vestim_fmu_instance *fmu = (vestim_fmu_instance *)c;
    size_t i;
    if (!allowed(fmu, "fmi2SetReal", SETTABLE)) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        double *slot = real_slot(fmu, vr[i]);
        if (slot == NULL || vestim_fmu_reals[vr[i]].kind == VESTIM_FMU_OUTPUT) {
            log_error(fmu, fmi2Error, "fmi2SetReal", "no input or parameter has value reference %u", vr[i]);
            return fmi2Error;
        }
        if (vestim_fmu_reals[vr[i]].kind == VESTIM_FMU_PARAMETER && !isfinite(value[i])) {
            log_error(fmu, fmi2Error, "fmi2SetReal", "parameter %s must be finite, got %g", vestim_fmu_reals[vr[i]].name, value[i]);
            return fmi2Error;
        }
        *slot = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    vestim_fmu_instance *fmu = (vestim_fmu_instance *)c;
    size_t i;
    if (!allowed(fmu, "fmi2GetInteger", ANY_MODE)) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] != VESTIM_FMU_STATUS_VR) {
            log_error(fmu, fmi2Error, "fmi2GetInteger", "no Integer variable has value reference %u", vr[i]);
            return fmi2Error;
        }
        value[i] = fmu->status;
    }
    return fmi2OK;
}

/* The setters and getters of types this FMU has no variable of: fine for no value reference. */
static fmi2Status no_variables(fmi2Component c, const char *function, size_t nvr, const fmi2ValueReference vr[])
{
    vestim_fmu_instance *fmu = (vestim_fmu_instance *)c;
    if (!allowed(fmu, function, ANY_MODE)) {
        return fmi2Error;
    }
    if (nvr > 0) {
        log_error(fmu, fmi2Error, function, "no variable of this type can be set or got (value reference %u)", vr[0]);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    (void)value;
    return no_variables(c, "fmi2SetInteger", nvr, vr); /* the one Integer, status, is an output */
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    (void)value;
    return no_variables(c, "fmi2GetBoolean", nvr, vr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    (void)value;
    return no_variables(c, "fmi2SetBoolean", nvr, vr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)value;
    return no_variables(c, "fmi2GetString", nvr, vr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)value;
    return no_variables(c, "fmi2SetString", nvr, vr);
}

/* ---- FMU state and directional derivatives: not provided (canGetAndSetFMUstate="false") ---- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    return unsupported(c, "fmi2GetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    (void)FMUstate;
    return unsupported(c, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    return unsupported(c, "fmi2FreeFMUstate");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    (void)size;
    return unsupported(c, "fmi2SerializedFMUstateSize");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    (void)FMUstate;
    (void)serializedState;
    (void)size;
    return unsupported(c, "fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate *FMUstate)
{
    (void)serializedState;
    (void)size;
    (void)FMUstate;
    return unsupported(c, "fmi2DeSerializeFMUstate");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

/* ---- model exchange: not provided (the FMU is co-simulation only) ---- */

fmi2Status fmi2EnterEventMode(fmi2Component c) { return unsupported(c, "fmi2EnterEventMode"); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo)
{
    (void)eventInfo;
    return unsupported(c, "fmi2NewDiscreteStates");
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { return unsupported(c, "fmi2EnterContinuousTimeMode"); }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint, fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    return unsupported(c, "fmi2CompletedIntegratorStep");
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    (void)time;
    return unsupported(c, "fmi2SetTime");
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    (void)x;
    (void)nx;
    return unsupported(c, "fmi2SetContinuousStates");
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    (void)derivatives;
    (void)nx;
    return unsupported(c, "fmi2GetDerivatives");
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    (void)eventIndicators;
    (void)ni;
    return unsupported(c, "fmi2GetEventIndicators");
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    (void)x;
    (void)nx;
    return unsupported(c, "fmi2GetContinuousStates");
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    (void)x_nominal;
    (void)nx;
    return unsupported(c, "fmi2GetNominalsOfContinuousStates");
}

/* ---- co-simulation ---- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    vestim_fmu_instance *fmu = (vestim_fmu_instance *)c;
    vestim_estimate estimate;
    double dt;
    int status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(fmu, "fmi2DoStep", 1u << MODE_STEP)) {
        return fmi2Error;
    }
    /* the first step's dt is ignored by the estimator: give it the step size, a valid one */
    dt = fmu->started ? currentCommunicationPoint - fmu->last_time : communicationStepSize;
    estimate = fmu->outputs;
    status = VESTIM_FMU_STEP(&fmu->state, &fmu->inputs, dt, &estimate);
    fmu->status = status;
    fmu->time = currentCommunicationPoint + communicationStepSize;
    if (status == VESTIM_STATUS_REJECTED) {
        log_error(fmu, fmi2Warning, "fmi2DoStep", "sample at t = %.17g s rejected: dt = %g s since the last accepted one is not > 0",
                  currentCommunicationPoint, dt);
        return fmi2Warning;
    }
    fmu->outputs = estimate;
    fmu->last_time = currentCommunicationPoint;
    fmu->started = 1;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

/* The asynchronous status queries: fmi2DoStep never returns fmi2Pending, so only the last time and "not terminated" exist. */
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return allowed((vestim_fmu_instance *)c, "fmi2GetStatus", ANY_MODE) ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    vestim_fmu_instance *fmu = (vestim_fmu_instance *)c;
    if (!allowed(fmu, "fmi2GetRealStatus", ANY_MODE)) {
        return fmi2Error;
    }
    if (s != fmi2LastSuccessfulTime) {
        return fmi2Discard;
    }
    *value = fmu->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return allowed((vestim_fmu_instance *)c, "fmi2GetIntegerStatus", ANY_MODE) ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    if (!allowed((vestim_fmu_instance *)c, "fmi2GetBooleanStatus", ANY_MODE)) {
        return fmi2Error;
    }
    if (s != fmi2Terminated) {
        return fmi2Discard;
    }
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return allowed((vestim_fmu_instance *)c, "fmi2GetStringStatus", ANY_MODE) ? fmi2Discard : fmi2Error;
}
