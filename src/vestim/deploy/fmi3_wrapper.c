/*
 * FMI 3.0 co-simulation interface of a vestim estimator (written for vestim's FMU export).
 *
 * This file is the same for every estimator: what differs (the estimator's header, its
 * types and functions, the instantiation token and the value-reference table) comes from the
 * generated "vestim_fmu_table.h" beside it (the same table as the FMI 2.0 wrapper's; its
 * VESTIM_FMU_GUID is the instantiation token here).
 *
 * Variables: the inputs, the outputs vx_hat, vy_hat, yaw_rate_hat, beta_hat and the tunable
 * parameters are Float64; the output status is Int32; the independent variable time (Float64,
 * got only) comes after it.  Value references are unique over all types, as FMI 3.0 wants.
 *
 * Timing: fmi3DoStep(t, h) runs one estimator step on the inputs set for time t, with dt the
 * time since the previous accepted step's t (the first step's dt is ignored by the estimator).
 * Its estimate is the output from t + h on: the outputs lag the inputs by one communication
 * step, and no output depends on an input directly.  Before the first step the outputs are 0.
 * A step the estimator rejects (t did not advance) changes nothing but the status output,
 * which becomes VESTIM_STATUS_REJECTED (-1); fmi3DoStep then returns fmi3Warning.
 *
 * Memory: the instance and its name through malloc, both freed by fmi3FreeInstance.
 */

#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fmu_core.h"

typedef struct {
    vestim_fmu_core core; /* first: the instance is its core */
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback logger;
    char *name;
} vestim_fmu_instance;

static fmi3Status status_of(vestim_fmu_result result)
{
    return result == VESTIM_FMU_OK ? fmi3OK : result == VESTIM_FMU_WARNING ? fmi3Warning : fmi3Error;
}

static void vestim_fmu_log(const vestim_fmu_core *core, vestim_fmu_result result, const char *function, const char *text)
{
    const vestim_fmu_instance *fmu = (const vestim_fmu_instance *)(const void *)core;
    fmi3Status status = status_of(result);
    char message[480];
    if (fmu->logger == NULL) {
        return;
    }
    snprintf(message, sizeof message, "%s: %s", function, text);
    fmu->logger(fmu->environment, status, status == fmi3Warning ? "logWarning" : "logError", message);
}

/* An error for a function this FMU does not provide (its capability flags say so). */
static fmi3Status unsupported(fmi3Instance instance, const char *function) { return status_of(core_unsupported((vestim_fmu_core *)instance, function)); }

/* ---- common functions ---- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories, const fmi3String categories[])
{
    (void)loggingOn;
    (void)nCategories;
    (void)categories;
    return allowed((vestim_fmu_core *)instance, "fmi3SetDebugLogging", ANY_MODE) ? fmi3OK : fmi3Error;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    if (logMessage != NULL) {
        char message[400];
        snprintf(message, sizeof message, "fmi3InstantiateModelExchange: %s is a co-simulation FMU only", instanceName != NULL ? instanceName : "");
        logMessage(instanceEnvironment, fmi3Error, "logError", message);
    }
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[], size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    vestim_fmu_instance *fmu;
    const char *name = instanceName != NULL ? instanceName : "";
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)earlyReturnAllowed; /* fmi3DoStep never returns early */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    if (instantiationToken == NULL || strcmp(instantiationToken, VESTIM_FMU_GUID) != 0 || eventModeUsed || nRequiredIntermediateVariables > 0) {
        if (logMessage != NULL) {
            logMessage(instanceEnvironment, fmi3Error, "logError",
                       eventModeUsed ? "fmi3InstantiateCoSimulation: this FMU has no event mode"
                       : nRequiredIntermediateVariables > 0 ? "fmi3InstantiateCoSimulation: this FMU has no intermediate variables"
                                                            : "fmi3InstantiateCoSimulation: the instantiation token is not this FMU's");
        }
        return NULL;
    }
    fmu = (vestim_fmu_instance *)calloc(1, sizeof *fmu);
    if (fmu == NULL) {
        return NULL;
    }
    fmu->environment = instanceEnvironment;
    fmu->logger = logMessage;
    fmu->name = (char *)malloc(strlen(name) + 1);
    if (fmu->name == NULL) {
        free(fmu);
        return NULL;
    }
    memcpy(fmu->name, name, strlen(name) + 1);
    set_start_values(&fmu->core);
    return fmu;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    if (logMessage != NULL) {
        char message[400];
        snprintf(message, sizeof message, "fmi3InstantiateScheduledExecution: %s is a co-simulation FMU only", instanceName != NULL ? instanceName : "");
        logMessage(instanceEnvironment, fmi3Error, "logError", message);
    }
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    vestim_fmu_instance *fmu = (vestim_fmu_instance *)instance;
    if (fmu == NULL) {
        return;
    }
    free(fmu->name);
    free(fmu);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    vestim_fmu_core *core = (vestim_fmu_core *)instance;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (core_set_start_time(core, "fmi3EnterInitializationMode", startTime) != VESTIM_FMU_OK) {
        return fmi3Error;
    }
    return status_of(core_switch(core, "fmi3EnterInitializationMode", MODE_INSTANTIATED, MODE_INITIALIZATION));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    return status_of(core_exit_initialization((vestim_fmu_core *)instance, "fmi3ExitInitializationMode"));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) { return unsupported(instance, "fmi3EnterEventMode"); }

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    return status_of(core_switch((vestim_fmu_core *)instance, "fmi3Terminate", MODE_STEP, MODE_TERMINATED));
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    return status_of(core_reset((vestim_fmu_core *)instance, "fmi3Reset"));
}

/* ---- getting and setting values ---- */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    return status_of(
        core_get_reals((vestim_fmu_core *)instance, "fmi3GetFloat64", "Float64", 1, valueReferences, nValueReferences, values, nValues));
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 values[],
                          size_t nValues)
{
    return status_of(core_set_reals((vestim_fmu_core *)instance, "fmi3SetFloat64", valueReferences, nValueReferences, values, nValues));
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int32 values[], size_t nValues)
{
    return status_of(core_get_status((vestim_fmu_core *)instance, "fmi3GetInt32", "Int32", valueReferences, nValueReferences, values, nValues));
}

/* The setters and getters of types this FMU has no variable of: fine for no value reference. */
static fmi3Status no_variables(fmi3Instance instance, const char *function, size_t nvr, const fmi3ValueReference vr[])
{
    return status_of(core_no_variables((vestim_fmu_core *)instance, function, nvr, vr));
}

/* One getter or setter of a type without variables: its arguments but the first three unused. */
#define NO_VARIABLES(function, values_type)                                                                            \
    fmi3Status function(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                        values_type values[], size_t nValues)                                                          \
    {                                                                                                                  \
        (void)values;                                                                                                  \
        (void)nValues;                                                                                                 \
        return no_variables(instance, #function, nValueReferences, valueReferences);                                  \
    }

NO_VARIABLES(fmi3GetFloat32, fmi3Float32)
NO_VARIABLES(fmi3GetInt8, fmi3Int8)
NO_VARIABLES(fmi3GetUInt8, fmi3UInt8)
NO_VARIABLES(fmi3GetInt16, fmi3Int16)
NO_VARIABLES(fmi3GetUInt16, fmi3UInt16)
NO_VARIABLES(fmi3GetUInt32, fmi3UInt32)
NO_VARIABLES(fmi3GetInt64, fmi3Int64)
NO_VARIABLES(fmi3GetUInt64, fmi3UInt64)
NO_VARIABLES(fmi3GetBoolean, fmi3Boolean)
NO_VARIABLES(fmi3GetString, fmi3String)
NO_VARIABLES(fmi3SetFloat32, const fmi3Float32)
NO_VARIABLES(fmi3SetInt8, const fmi3Int8)
NO_VARIABLES(fmi3SetUInt8, const fmi3UInt8)
NO_VARIABLES(fmi3SetInt16, const fmi3Int16)
NO_VARIABLES(fmi3SetUInt16, const fmi3UInt16)
NO_VARIABLES(fmi3SetInt32, const fmi3Int32) /* the one Int32, status, is an output */
NO_VARIABLES(fmi3SetUInt32, const fmi3UInt32)
NO_VARIABLES(fmi3SetInt64, const fmi3Int64)
NO_VARIABLES(fmi3SetUInt64, const fmi3UInt64)
NO_VARIABLES(fmi3SetBoolean, const fmi3Boolean)
NO_VARIABLES(fmi3SetString, const fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues)
{
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_variables(instance, "fmi3GetBinary", nValueReferences, valueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_variables(instance, "fmi3SetBinary", nValueReferences, valueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Clock values[])
{
    (void)values;
    return no_variables(instance, "fmi3GetClock", nValueReferences, valueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Clock values[])
{
    (void)values;
    return no_variables(instance, "fmi3SetClock", nValueReferences, valueReferences);
}

/* ---- variable dependencies, FMU state, derivatives, configuration, clocks: not provided (the capability flags say so) ---- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference, size_t *nDependencies)
{
    (void)valueReference;
    (void)nDependencies;
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return unsupported(instance, "fmi3GetVariableDependencies");
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    (void)FMUState;
    return unsupported(instance, "fmi3GetFMUState");
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    (void)FMUState;
    return unsupported(instance, "fmi3SetFMUState");
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    (void)FMUState;
    return unsupported(instance, "fmi3FreeFMUState");
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    (void)FMUState;
    (void)size;
    return unsupported(instance, "fmi3SerializedFMUStateSize");
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    (void)FMUState;
    (void)serializedState;
    (void)size;
    return unsupported(instance, "fmi3SerializeFMUState");
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size, fmi3FMUState *FMUState)
{
    (void)serializedState;
    (void)size;
    (void)FMUState;
    return unsupported(instance, "fmi3DeserializeFMUState");
}

/* The two derivative functions: the same arguments. */
#define NO_DERIVATIVE(function)                                                                                                        \
    fmi3Status function(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], \
                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)         \
    {                                                                                                                                  \
        (void)unknowns;                                                                                                                \
        (void)nUnknowns;                                                                                                               \
        (void)knowns;                                                                                                                  \
        (void)nKnowns;                                                                                                                 \
        (void)seed;                                                                                                                    \
        (void)nSeed;                                                                                                                   \
        (void)sensitivity;                                                                                                             \
        (void)nSensitivity;                                                                                                            \
        return unsupported(instance, #function);                                                                                       \
    }

NO_DERIVATIVE(fmi3GetDirectionalDerivative)
NO_DERIVATIVE(fmi3GetAdjointDerivative)

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { return unsupported(instance, "fmi3EnterConfigurationMode"); }

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { return unsupported(instance, "fmi3ExitConfigurationMode"); }

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 shifts[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return unsupported(instance, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return unsupported(instance, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 intervals[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    return unsupported(instance, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return unsupported(instance, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 shifts[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return unsupported(instance, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return unsupported(instance, "fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { return unsupported(instance, "fmi3EvaluateDiscreteStates"); }

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged, fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate;
    (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined;
    (void)nextEventTime;
    return unsupported(instance, "fmi3UpdateDiscreteStates");
}

/* ---- model exchange: not provided (the FMU is co-simulation only) ---- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { return unsupported(instance, "fmi3EnterContinuousTimeMode"); }

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    return unsupported(instance, "fmi3CompletedIntegratorStep");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    return unsupported(instance, "fmi3SetTime");
}

/* The four model-exchange functions on an array of the continuous states' size. */
#define NO_STATES(function, values_type)                                      \
    fmi3Status function(fmi3Instance instance, values_type values[], size_t n) \
    {                                                                         \
        (void)values;                                                         \
        (void)n;                                                              \
        return unsupported(instance, #function);                              \
    }

NO_STATES(fmi3SetContinuousStates, const fmi3Float64)
NO_STATES(fmi3GetContinuousStateDerivatives, fmi3Float64)
NO_STATES(fmi3GetEventIndicators, fmi3Float64)
NO_STATES(fmi3GetContinuousStates, fmi3Float64)
NO_STATES(fmi3GetNominalsOfContinuousStates, fmi3Float64)

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    return unsupported(instance, "fmi3GetNumberOfEventIndicators");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    return unsupported(instance, "fmi3GetNumberOfContinuousStates");
}

/* ---- co-simulation ---- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) { return unsupported(instance, "fmi3EnterStepMode"); /* only after event mode */ }

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues)
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)orders;
    (void)values;
    (void)nValues;
    return unsupported(instance, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    vestim_fmu_core *core = (vestim_fmu_core *)instance;
    vestim_fmu_result result;
    (void)noSetFMUStatePriorToCurrentPoint;
    result = core_do_step(core, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    if (result != VESTIM_FMU_ERROR) {
        *eventHandlingNeeded = fmi3False;
        *terminateSimulation = fmi3False;
        *earlyReturn = fmi3False;
        *lastSuccessfulTime = core->time;
    }
    return status_of(result);
}

/* ---- scheduled execution: not provided ---- */

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime)
{
    (void)clockReference;
    (void)activationTime;
    return unsupported(instance, "fmi3ActivateModelPartition");
}
