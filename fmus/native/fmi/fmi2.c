/* FMI 2.0 co-simulation entry points over the shared layer (model.h, instance.c).
 *
 * Only type conversions and the FMI 2.0 names live here; the behaviour is instance.c's.
 * Model exchange is not offered (the model description declares co-simulation only): its
 * functions exist, as the standard's header declares them, and return fmi2Error.
 */
#include <stdlib.h>
#include <string.h>

#include "config.h"
#include "fmi2Functions.h"
#include "model.h"

#define INST ((Instance *)c)
#define MAX_BATCH 64

static void fmi2_log(Instance *inst, int status, const char *category, const char *message) {
    fmi2CallbackLogger logger = (fmi2CallbackLogger)inst->logger;
    if (logger) logger(inst->env, inst->name, (fmi2Status)status, category, message);
}

/* The folder of a file URI (file:///a/b, file:/a/b, file://localhost/a/b), '/'-terminated,
   percent escapes decoded; NULL for none. */
static char *uri_to_path(const char *uri) {
    const char *at;
    char *out, *w;
    size_t n;
    if (uri == NULL || uri[0] == '\0') return NULL;
    at = uri;
    if (strncmp(at, "file://localhost/", 17) == 0) at += 16;
    else if (strncmp(at, "file:///", 8) == 0) at += 7;
    else if (strncmp(at, "file:/", 6) == 0) at += 5;
    n = strlen(at);
    out = malloc(n + 2);
    if (out == NULL) return NULL;
    for (w = out; *at; at++) {
        if (at[0] == '%' && at[1] && at[2]) {
            char hex[3] = {at[1], at[2], '\0'};
            *w++ = (char)strtol(hex, NULL, 16);
            at += 2;
        } else {
            *w++ = *at;
        }
    }
    if (w == out || w[-1] != '/') *w++ = '/';
    *w = '\0';
    return out;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    if (c == NULL) return fmi2Error;
    INST->logging_on = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    Instance *inst;
    char *resources;
    void (*logger)(void) = functions ? (void (*)(void))functions->logger : NULL;
    void *env = functions ? functions->componentEnvironment : NULL;
    (void)visible;
    if (fmuType != fmi2CoSimulation) {
        if (functions && functions->logger)
            functions->logger(env, instanceName, fmi2Error, "logStatusError",
                              MODEL_NAME ": only co-simulation is offered (fmi2CoSimulation)");
        return NULL;
    }
    resources = uri_to_path(fmuResourceLocation);
    inst = instance_new("fmi2", instanceName, fmuGUID, resources, loggingOn, fmi2_log, env, logger);
    free(resources);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) { instance_free(INST); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!instance_allowed(INST, "SetupExperiment", IN(MODE_INSTANTIATED))) return fmi2Error;
    INST->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    if (c == NULL) return fmi2Error;
    return (fmi2Status)instance_enter_init(INST, INST->time);
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return c ? (fmi2Status)instance_exit_init(INST) : fmi2Error;
}
fmi2Status fmi2Terminate(fmi2Component c) {
    return c ? (fmi2Status)instance_terminate(INST) : fmi2Error;
}
fmi2Status fmi2Reset(fmi2Component c) { return c ? (fmi2Status)instance_reset(INST) : fmi2Error; }

/* ---- values --------------------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    return c ? (fmi2Status)instance_get_real(INST, vr, nvr, value, VT_REAL) : fmi2Error;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    return c ? (fmi2Status)instance_set_real(INST, vr, nvr, value, VT_REAL) : fmi2Error;
}

/* Integers and Booleans pass through doubles, in batches. */
static fmi2Status get_ints(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                           int value[], int type) {
    double buf[MAX_BATCH];
    size_t done = 0, k;
    if (c == NULL) return fmi2Error;
    while (done < nvr) {
        size_t n = nvr - done < MAX_BATCH ? nvr - done : MAX_BATCH;
        int status = instance_get_real(INST, vr + done, n, buf, type);
        if (status != ST_OK) return (fmi2Status)status;
        for (k = 0; k < n; k++) value[done + k] = (int)buf[k];
        done += n;
    }
    return fmi2OK;
}
static fmi2Status set_ints(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                           const int value[], int type) {
    double buf[MAX_BATCH];
    size_t done = 0, k;
    if (c == NULL) return fmi2Error;
    while (done < nvr) {
        size_t n = nvr - done < MAX_BATCH ? nvr - done : MAX_BATCH;
        int status;
        for (k = 0; k < n; k++) buf[k] = (double)value[done + k];
        status = instance_set_real(INST, vr + done, n, buf, type);
        if (status != ST_OK) return (fmi2Status)status;
        done += n;
    }
    return fmi2OK;
}

/* fmi2Get<Kind> and fmi2Set<Kind> of an integer-valued kind (both fmi2Integer, an int). */
#define INT_ACCESSORS(Kind, vt)                                                              \
    fmi2Status fmi2Get##Kind(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,     \
                             fmi2##Kind value[]) {                                           \
        return get_ints(c, vr, nvr, value, vt);                                              \
    }                                                                                        \
    fmi2Status fmi2Set##Kind(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,     \
                             const fmi2##Kind value[]) {                                     \
        return set_ints(c, vr, nvr, value, vt);                                              \
    }
INT_ACCESSORS(Integer, VT_INTEGER)
INT_ACCESSORS(Boolean, VT_BOOLEAN)
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    return c ? (fmi2Status)instance_get_text(INST, vr, nvr, value) : fmi2Error;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    return c ? (fmi2Status)instance_set_text(INST, vr, nvr, value) : fmi2Error;
}

/* ---- FMU state (state.c) -------------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    return (fmi2Status)state_get(INST, "GetFMUstate", state);
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    return (fmi2Status)state_set(INST, "SetFMUstate", state);
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    return (fmi2Status)state_free(INST, state);
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    return (fmi2Status)state_size(INST, state, size);
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size) {
    return (fmi2Status)state_serialize(INST, "SerializeFMUstate", state, bytes, size);
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state) {
    return (fmi2Status)state_deserialize(INST, "DeSerializeFMUstate", bytes, size, state);
}

/* ---- co-simulation -------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    if (c == NULL) return fmi2Error;
    return (fmi2Status)instance_do_step(INST, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    inst_log(INST, ST_ERROR, "%s: fmi2CancelStep: doStep never runs asynchronously", MODEL_NAME);
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    if (c == NULL || value == NULL) return fmi2Error;
    *value = fmi2OK;
    return fmi2Discard; /* no asynchronous step to report on */
}
/* fmi2Get<Kind>Status: the one kind answered (`known`, with `answer`), any other discarded;
   no kind at all for NONE (an integer or a string status: nothing to report). */
#define STATUS_OF(Kind, known, answer)                                                       \
    fmi2Status fmi2Get##Kind##Status(fmi2Component c, const fmi2StatusKind s,              \
                                     fmi2##Kind *value) {                                    \
        if (c == NULL || value == NULL) return fmi2Error;                                    \
        if ((known) == NONE || s != (known)) return fmi2Discard;                             \
        *value = (answer);                                                                   \
        return fmi2OK;                                                                       \
    }
#define NONE ((fmi2StatusKind)-1)
STATUS_OF(Real, fmi2LastSuccessfulTime, INST->time)
STATUS_OF(Boolean, fmi2Terminated, fmi2False) /* never terminated by the slave itself */
STATUS_OF(Integer, NONE, 0)
STATUS_OF(String, NONE, NULL)
#undef NONE

/* The stubs below name their parameters (the FMI headers' prototypes) and use none. */
#pragma GCC diagnostic ignored "-Wunused-parameter"

/* ---- not offered: derivatives and model exchange -------------------------------------- */

#define NOT_OFFERED(what)                                                                    \
    do {                                                                                     \
        if (c) inst_log(INST, ST_ERROR, "%s: %s is not offered by this FMU", MODEL_NAME,     \
                        what);                                                               \
        return fmi2Error;                                                                    \
    } while (0)

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    NOT_OFFERED("fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    NOT_OFFERED("fmi2SetRealInputDerivatives (canInterpolateInputs is false)");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    NOT_OFFERED("fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder is 0)");
}
fmi2Status fmi2EnterEventMode(fmi2Component c) { NOT_OFFERED("model exchange"); }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    NOT_OFFERED("model exchange");
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { NOT_OFFERED("model exchange"); }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminate) {
    NOT_OFFERED("model exchange");
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) { NOT_OFFERED("model exchange"); }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    NOT_OFFERED("model exchange");
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    NOT_OFFERED("model exchange");
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    NOT_OFFERED("model exchange");
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    NOT_OFFERED("model exchange");
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    NOT_OFFERED("model exchange");
}
