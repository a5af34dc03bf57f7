/* FMI 3.0 co-simulation entry points over the shared layer (model.h, instance.c).
 *
 * Only type conversions and the FMI 3.0 names live here; the behaviour is instance.c's.
 * Every function of the standard's header exists; those of model exchange, scheduled
 * execution, clocks, event mode and the types the model has no variable of return fmi3Error
 * saying so.
 */
#include <stdlib.h>
#include <string.h>

#include "config.h"
#include "fmi3Functions.h"
#include "model.h"

#define INST ((Instance *)instance)
#define MAX_BATCH 64

static void fmi3_log(Instance *inst, int status, const char *category, const char *message) {
    fmi3LogMessageCallback logger = (fmi3LogMessageCallback)inst->logger;
    if (logger) logger(inst->env, (fmi3Status)status, category, message);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    (void)nCategories;
    (void)categories;
    if (instance == NULL) return fmi3Error;
    INST->logging_on = loggingOn;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    char *resources = NULL;
    Instance *inst;
    (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    if (eventModeUsed) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       MODEL_NAME ": event mode is not offered (the model has no clocks)");
        return NULL;
    }
    if (resourcePath && resourcePath[0]) {
        size_t n = strlen(resourcePath);
        resources = malloc(n + 2);
        if (resources == NULL) return NULL;
        memcpy(resources, resourcePath, n + 1);
        if (resources[n - 1] != '/' && resources[n - 1] != '\\') strcat(resources, "/");
    }
    inst = instance_new("fmi3", instanceName, instantiationToken, resources, loggingOn, fmi3_log,
                        instanceEnvironment, (void (*)(void))logMessage);
    free(resources);
    return inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken, fmi3String resourcePath,
                                          fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   MODEL_NAME ": only co-simulation is offered");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   MODEL_NAME ": only co-simulation is offered");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { instance_free(INST); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    return instance ? (fmi3Status)instance_enter_init(INST, startTime) : fmi3Error;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    return instance ? (fmi3Status)instance_exit_init(INST) : fmi3Error;
}
fmi3Status fmi3Terminate(fmi3Instance instance) {
    return instance ? (fmi3Status)instance_terminate(INST) : fmi3Error;
}
fmi3Status fmi3Reset(fmi3Instance instance) {
    return instance ? (fmi3Status)instance_reset(INST) : fmi3Error;
}

/* ---- values --------------------------------------------------------------------------- */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues) {
    (void)nValues;
    return instance ? (fmi3Status)instance_get_real(INST, vr, nvr, values, VT_REAL) : fmi3Error;
}
fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    (void)nValues;
    return instance ? (fmi3Status)instance_set_real(INST, vr, nvr, values, VT_REAL) : fmi3Error;
}

/* Int32 and Boolean values pass through doubles, in batches: into / from `ints` or, when it
   is NULL, `bools`. */
static fmi3Status get_batched(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                              int type, fmi3Int32 *ints, fmi3Boolean *bools) {
    double buf[MAX_BATCH];
    size_t done = 0, k;
    if (instance == NULL) return fmi3Error;
    while (done < nvr) {
        size_t n = nvr - done < MAX_BATCH ? nvr - done : MAX_BATCH;
        int status = instance_get_real(INST, vr + done, n, buf, type);
        if (status != ST_OK) return (fmi3Status)status;
        for (k = 0; k < n; k++) {
            if (ints) ints[done + k] = (fmi3Int32)buf[k];
            else bools[done + k] = buf[k] != 0.0;
        }
        done += n;
    }
    return fmi3OK;
}
static fmi3Status set_batched(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                              int type, const fmi3Int32 *ints, const fmi3Boolean *bools) {
    double buf[MAX_BATCH];
    size_t done = 0, k;
    if (instance == NULL) return fmi3Error;
    while (done < nvr) {
        size_t n = nvr - done < MAX_BATCH ? nvr - done : MAX_BATCH;
        int status;
        for (k = 0; k < n; k++)
            buf[k] = ints ? (double)ints[done + k] : (bools[done + k] ? 1.0 : 0.0);
        status = instance_set_real(INST, vr + done, n, buf, type);
        if (status != ST_OK) return (fmi3Status)status;
        done += n;
    }
    return fmi3OK;
}

/* fmi3Get<Kind> and fmi3Set<Kind> of Int32 or Boolean (`as`: the values as the batch's ints,
   or as its bools). */
#define BATCHED(Kind, vt, as_ints, as_bools)                                                 \
    fmi3Status fmi3Get##Kind(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                             fmi3##Kind values[], size_t nValues) {                          \
        (void)nValues;                                                                       \
        return get_batched(instance, vr, nvr, vt, as_ints, as_bools);                        \
    }                                                                                        \
    fmi3Status fmi3Set##Kind(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                             const fmi3##Kind values[], size_t nValues) {                    \
        (void)nValues;                                                                       \
        return set_batched(instance, vr, nvr, vt, as_ints, as_bools);                        \
    }
BATCHED(Int32, VT_INTEGER, values, NULL)
BATCHED(Boolean, VT_BOOLEAN, NULL, values)
fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues) {
    (void)nValues;
    return instance ? (fmi3Status)instance_get_text(INST, vr, nvr, values) : fmi3Error;
}
fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues) {
    (void)nValues;
    return instance ? (fmi3Status)instance_set_text(INST, vr, nvr, values) : fmi3Error;
}

/* The types the model has no variable of. */
#define NO_SUCH_TYPE(T, what)                                                                 \
    fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,   \
                          what values[], size_t nValues) {                                    \
        (void)vr; (void)nvr; (void)values; (void)nValues;                                     \
        if (instance) inst_log(INST, ST_ERROR, "%s: fmi3Get" #T ": the model has no " #T      \
                               " variable", MODEL_NAME);                                      \
        return fmi3Error;                                                                     \
    }                                                                                         \
    fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,   \
                          const what values[], size_t nValues) {                              \
        (void)vr; (void)nvr; (void)values; (void)nValues;                                     \
        if (instance) inst_log(INST, ST_ERROR, "%s: fmi3Set" #T ": the model has no " #T      \
                               " variable", MODEL_NAME);                                      \
        return fmi3Error;                                                                     \
    }
NO_SUCH_TYPE(Float32, fmi3Float32)
NO_SUCH_TYPE(Int8, fmi3Int8)
NO_SUCH_TYPE(UInt8, fmi3UInt8)
NO_SUCH_TYPE(Int16, fmi3Int16)
NO_SUCH_TYPE(UInt16, fmi3UInt16)
NO_SUCH_TYPE(UInt32, fmi3UInt32)
NO_SUCH_TYPE(Int64, fmi3Int64)
NO_SUCH_TYPE(UInt64, fmi3UInt64)

/* The stubs below name their parameters (the FMI headers' prototypes) and use none. */
#pragma GCC diagnostic ignored "-Wunused-parameter"

#define NOT_OFFERED(what)                                                                    \
    do {                                                                                     \
        if (instance) inst_log(INST, ST_ERROR, "%s: %s is not offered by this FMU",          \
                               MODEL_NAME, what);                                            \
        return fmi3Error;                                                                    \
    } while (0)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    NOT_OFFERED("fmi3GetBinary (no Binary variable)");
}
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    NOT_OFFERED("fmi3SetBinary (no Binary variable)");
}
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[]) { NOT_OFFERED("fmi3GetClock (no clock)"); }
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[]) { NOT_OFFERED("fmi3SetClock (no clock)"); }

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference vr,
                                               size_t *nDependencies) {
    if (instance == NULL || nDependencies == NULL) return fmi3Error;
    *nDependencies = 0; /* no direct feedthrough: every output depends on no input */
    return fmi3OK;
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)elementIndicesOfIndependents; (void)dependencyKinds;
    return instance && nDependencies == 0 ? fmi3OK : fmi3Error;
}

/* ---- FMU state (state.c) -------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state) {
    return (fmi3Status)state_get(INST, "GetFMUState", state);
}
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state) {
    return (fmi3Status)state_set(INST, "SetFMUState", state);
}
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state) {
    return (fmi3Status)state_free(INST, state);
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState state, size_t *size) {
    return (fmi3Status)state_size(INST, state, size);
}
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state, fmi3Byte bytes[],
                                 size_t size) {
    return (fmi3Status)state_serialize(INST, "SerializeFMUState", state, bytes, size);
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte bytes[], size_t size,
                                   fmi3FMUState *state) {
    return (fmi3Status)state_deserialize(INST, "DeserializeFMUState", bytes, size, state);
}

/* ---- co-simulation -------------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    return instance_allowed(INST, "EnterStepMode", IN(MODE_STEP)) ? fmi3OK : fmi3Error;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    int status;
    if (instance == NULL) return fmi3Error;
    status = instance_do_step(INST, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = INST->time;
    return (fmi3Status)status;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Int32 order[], fmi3Float64 values[],
                                    size_t nValues) {
    NOT_OFFERED("fmi3GetOutputDerivatives (maxOutputDerivativeOrder is 0)");
}
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    NOT_OFFERED("fmi3GetDirectionalDerivative");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    NOT_OFFERED("fmi3GetAdjointDerivative");
}

/* ---- not offered: configuration, clocks, events, model exchange, scheduled execution --- */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { NOT_OFFERED("configuration mode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { NOT_OFFERED("configuration mode"); }
fmi3Status fmi3EnterEventMode(fmi3Instance instance) { NOT_OFFERED("event mode"); }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) { NOT_OFFERED("clocks"); }
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) { NOT_OFFERED("clocks"); }
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) { NOT_OFFERED("clocks"); }
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    NOT_OFFERED("clocks");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, const fmi3Float64 intervals[]) {
    NOT_OFFERED("clocks");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) { NOT_OFFERED("clocks"); }
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) { NOT_OFFERED("clocks"); }
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    NOT_OFFERED("clocks");
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { NOT_OFFERED("event mode"); }
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) { NOT_OFFERED("event mode"); }
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { NOT_OFFERED("model exchange"); }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    NOT_OFFERED("model exchange");
}
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { NOT_OFFERED("model exchange"); }
fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) { NOT_OFFERED("model exchange"); }
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    NOT_OFFERED("model exchange");
}
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) { NOT_OFFERED("model exchange"); }
fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) { NOT_OFFERED("model exchange"); }
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    NOT_OFFERED("model exchange");
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    if (instance == NULL || nEventIndicators == NULL) return fmi3Error;
    *nEventIndicators = 0;
    return fmi3OK;
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    if (instance == NULL || nContinuousStates == NULL) return fmi3Error;
    *nContinuousStates = 0;
    return fmi3OK;
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    NOT_OFFERED("scheduled execution");
}
