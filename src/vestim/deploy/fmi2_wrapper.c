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

#include <stddef.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_core.h"

typedef struct {
    vestim_fmu_core core; /* first: the instance is its core */
    fmi2CallbackFunctions callbacks;
    char *name;
} vestim_fmu_instance;

static fmi2Status status_of(vestim_fmu_result result)
{
    return result == VESTIM_FMU_OK ? fmi2OK : result == VESTIM_FMU_WARNING ? fmi2Warning : fmi2Error;
}

static void vestim_fmu_log(const vestim_fmu_core *core, vestim_fmu_result result, const char *function, const char *text)
{
    const vestim_fmu_instance *fmu = (const vestim_fmu_instance *)(const void *)core;
    fmi2Status status = status_of(result);
    if (fmu->callbacks.logger != NULL) {
        fmu->callbacks.logger(fmu->callbacks.componentEnvironment, fmu->name, status, status == fmi2Warning ? "logWarning" : "logError",
                              "%s: %s", function, text);
    }
}

/* An error for a function this FMU does not provide (its capability flags say so). */
static fmi2Status unsupported(fmi2Component c, const char *function) { return status_of(core_unsupported((vestim_fmu_core *)c, function)); }

/* ---- common functions ---- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[])
{
    (void)loggingOn;
    (void)nCategories;
    (void)categories;
    return allowed((vestim_fmu_core *)c, "fmi2SetDebugLogging", ANY_MODE) ? fmi2OK : fmi2Error;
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
    set_start_values(&fmu->core);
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
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    return status_of(core_set_start_time((vestim_fmu_core *)c, "fmi2SetupExperiment", startTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return status_of(core_switch((vestim_fmu_core *)c, "fmi2EnterInitializationMode", MODE_INSTANTIATED, MODE_INITIALIZATION));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return status_of(core_exit_initialization((vestim_fmu_core *)c, "fmi2ExitInitializationMode"));
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    return status_of(core_switch((vestim_fmu_core *)c, "fmi2Terminate", MODE_STEP, MODE_TERMINATED));
}

fmi2Status fmi2Reset(fmi2Component c)
{
    return status_of(core_reset((vestim_fmu_core *)c, "fmi2Reset"));
}

/* ---- getting and setting values ---- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return status_of(core_get_reals((vestim_fmu_core *)c, "fmi2GetReal", "Real", 0, vr, nvr, value, nvr));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return status_of(core_set_reals((vestim_fmu_core *)c, "fmi2SetReal", vr, nvr, value, nvr));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    return status_of(core_get_status((vestim_fmu_core *)c, "fmi2GetInteger", "Integer", vr, nvr, value, nvr));
}

/* The setters and getters of types this FMU has no variable of: fine for no value reference. */
static fmi2Status no_variables(fmi2Component c, const char *function, size_t nvr, const fmi2ValueReference vr[])
{
    return status_of(core_no_variables((vestim_fmu_core *)c, function, nvr, vr));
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
    (void)noSetFMUStatePriorToCurrentPoint;
    return status_of(core_do_step((vestim_fmu_core *)c, "fmi2DoStep", currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

/* The asynchronous status queries: fmi2DoStep never returns fmi2Pending, so only the last time and "not terminated" exist. */
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return allowed((vestim_fmu_core *)c, "fmi2GetStatus", ANY_MODE) ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    vestim_fmu_core *core = (vestim_fmu_core *)c;
    if (!allowed(core, "fmi2GetRealStatus", ANY_MODE)) {
        return fmi2Error;
    }
    if (s != fmi2LastSuccessfulTime) {
        return fmi2Discard;
    }
    *value = core->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return allowed((vestim_fmu_core *)c, "fmi2GetIntegerStatus", ANY_MODE) ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    if (!allowed((vestim_fmu_core *)c, "fmi2GetBooleanStatus", ANY_MODE)) {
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
    return allowed((vestim_fmu_core *)c, "fmi2GetStringStatus", ANY_MODE) ? fmi2Discard : fmi2Error;
}
