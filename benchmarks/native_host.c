/* A minimal FMI co-simulation host with no Python: dlopen a native FMU's binary, instantiate,
 * step with set + doStep + get per step, free; then report the outputs, the time per step
 * and whether any libpython is mapped into the process (/proc/self/maps).
 *
 *   host VERSION LIBRARY TOKEN RESOURCES STEPS H VR_IN VR_OUT [CYCLES]
 *
 * VERSION 2 or 3; RESOURCES the resources folder (FMI 2.0: given as a file URI); VR_IN,
 * VR_OUT comma-separated value references ("-" for none); each input k at step n is
 * 1e-3 sin(2 pi (k + 1) 5 n h) (a small motion every block accepts), computed before the timed
 * loop, which makes only the FMI calls.  CYCLES > 0 first
 * instantiates and frees that many instances, and steps two instances interleaved (on
 * different inputs), the first compared bit for bit with a third stepped alone.
 * Output (one line): "ok steps=N ns_per_step=T libpython=0|1 y=v,v,...".
 */
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#define MAXV 64

static int version;
static void *lib;

typedef void (*Function)(void);

/* dlsym's object pointer as a function pointer (POSIX guarantees the conversion; memcpy keeps
   ISO C's -Wpedantic quiet). */
static Function sym(const char *name) {
    void *p = dlsym(lib, name);
    Function f;
    if (p == NULL) {
        fprintf(stderr, "missing symbol %s\n", name);
        exit(2);
    }
    memcpy(&f, &p, sizeof f);
    return f;
}

static void log2cb(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    fprintf(stderr, "[%s %d %s] %s\n", name, (int)status, category, message);
}
static void log3cb(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    (void)env;
    fprintf(stderr, "[%d %s] %s\n", (int)status, category, message);
}

static int parse_vrs(const char *text, unsigned *vr) {
    int n = 0;
    const char *at = text;
    if (strcmp(text, "-") == 0) return 0;
    while (*at && n < MAXV) {
        vr[n++] = (unsigned)strtoul(at, (char **)&at, 10);
        if (*at == ',') at++;
    }
    return n;
}

typedef struct Host {
    const char *token, *resources;
    unsigned vr_in[MAXV], vr_out[MAXV];
    int n_in, n_out;
    double h;
} Host;

static void *instantiate(const Host *H, const char *name) {
    void *c;
    if (version == 2) {
        static fmi2CallbackFunctions cb = {log2cb, calloc, free, NULL, NULL};
        char uri[4200];
        snprintf(uri, sizeof uri, "file://%s", H->resources);
        c = ((fmi2InstantiateTYPE *)sym("fmi2Instantiate"))(name, fmi2CoSimulation, H->token, uri,
                                                             &cb, fmi2False, fmi2False);
        if (c == NULL) return NULL;
        if (((fmi2SetupExperimentTYPE *)sym("fmi2SetupExperiment"))(c, 0, 0.0, 0.0, 0, 0.0) ||
            ((fmi2EnterInitializationModeTYPE *)sym("fmi2EnterInitializationMode"))(c) ||
            ((fmi2ExitInitializationModeTYPE *)sym("fmi2ExitInitializationMode"))(c))
            return NULL;
    } else {
        c = ((fmi3InstantiateCoSimulationTYPE *)sym("fmi3InstantiateCoSimulation"))(
            name, H->token, H->resources, 0, 0, 0, 0, NULL, 0, NULL, log3cb, NULL);
        if (c == NULL) return NULL;
        if (((fmi3EnterInitializationModeTYPE *)sym("fmi3EnterInitializationMode"))(
                c, 0, 0.0, 0.0, 0, 0.0) ||
            ((fmi3ExitInitializationModeTYPE *)sym("fmi3ExitInitializationMode"))(c))
            return NULL;
    }
    return c;
}

static void release(void *c) {
    if (version == 2) {
        ((fmi2TerminateTYPE *)sym("fmi2Terminate"))(c);
        ((fmi2FreeInstanceTYPE *)sym("fmi2FreeInstance"))(c);
    } else {
        ((fmi3TerminateTYPE *)sym("fmi3Terminate"))(c);
        ((fmi3FreeInstanceTYPE *)sym("fmi3FreeInstance"))(c);
    }
}

/* The inputs of step n (u holds n_in values). */
static void inputs(const Host *H, long n, double *u) {
    double t = (double)n * H->h;
    int k;
    for (k = 0; k < H->n_in; k++) u[k] = 1e-3 * sin(2.0 * 3.141592653589793 * (k + 1) * 5.0 * t);
}

/* One step of instance c at step n on the inputs u: set them, doStep, get the outputs into y. */
static int step_on(const Host *H, void *c, long n, const double *u, double *y) {
    double t = (double)n * H->h;
    if (version == 2) {
        static fmi2SetRealTYPE *set;
        static fmi2DoStepTYPE *doStep;
        static fmi2GetRealTYPE *get;
        if (set == NULL) {
            set = (fmi2SetRealTYPE *)sym("fmi2SetReal");
            doStep = (fmi2DoStepTYPE *)sym("fmi2DoStep");
            get = (fmi2GetRealTYPE *)sym("fmi2GetReal");
        }
        if (H->n_in && set(c, H->vr_in, (size_t)H->n_in, u)) return 1;
        if (doStep(c, t, H->h, fmi2True)) return 1;
        return get(c, H->vr_out, (size_t)H->n_out, y) != fmi2OK;
    } else {
        static fmi3SetFloat64TYPE *set;
        static fmi3DoStepTYPE *doStep;
        static fmi3GetFloat64TYPE *get;
        fmi3Boolean event, terminate, early;
        fmi3Float64 last;
        if (set == NULL) {
            set = (fmi3SetFloat64TYPE *)sym("fmi3SetFloat64");
            doStep = (fmi3DoStepTYPE *)sym("fmi3DoStep");
            get = (fmi3GetFloat64TYPE *)sym("fmi3GetFloat64");
        }
        if (H->n_in && set(c, H->vr_in, (size_t)H->n_in, u, (size_t)H->n_in)) return 1;
        if (doStep(c, t, H->h, 1, &event, &terminate, &early, &last)) return 1;
        return get(c, H->vr_out, (size_t)H->n_out, y, (size_t)H->n_out) != fmi3OK;
    }
}

static int step(const Host *H, void *c, long n, double *y) {
    double u[MAXV];
    inputs(H, n, u);
    return step_on(H, c, n, u, y);
}

static int libpython_mapped(void) {
    char line[4096];
    int found = 0;
    FILE *maps = fopen("/proc/self/maps", "r");
    if (maps == NULL) return -1;
    while (fgets(line, sizeof line, maps))
        if (strstr(line, "libpython")) found = 1;
    fclose(maps);
    return found;
}

int main(int argc, char **argv) {
    Host H;
    long steps, n, cycles = 0;
    double y[MAXV], y1[MAXV], y2[MAXV], seconds, cpu, *U;
    struct timespec t0, t1, c0, c1;
    void *c;
    int k;
    if (argc < 9) {
        fprintf(stderr, "usage: host VERSION LIBRARY TOKEN RESOURCES STEPS H VR_IN VR_OUT [CYCLES]\n");
        return 2;
    }
    version = atoi(argv[1]);
    lib = dlopen(argv[2], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 2;
    }
    H.token = argv[3];
    H.resources = argv[4];
    steps = atol(argv[5]);
    H.h = atof(argv[6]);
    H.n_in = parse_vrs(argv[7], H.vr_in);
    H.n_out = parse_vrs(argv[8], H.vr_out);
    if (argc > 9) cycles = atol(argv[9]);
    for (n = 0; n < cycles; n++) { /* instantiate/free cycles */
        c = instantiate(&H, "cycle");
        if (c == NULL) return fprintf(stderr, "instantiate failed in cycle %ld\n", n), 1;
        release(c);
    }
    if (cycles > 0) { /* two instances interleaved equal one alone, step for step */
        void *a = instantiate(&H, "a"), *b = instantiate(&H, "b"), *alone;
        double ya[MAXV];
        for (n = 0; n < 200; n++) /* b on other inputs (those of 1000 steps later) */
            if (step(&H, a, n, y1) || step(&H, b, n + 1000, y2)) return 1;
        alone = instantiate(&H, "alone");
        for (n = 0; n < 200; n++)
            if (step(&H, alone, n, ya)) return 1;
        for (k = 0; k < H.n_out; k++)
            if (memcmp(&ya[k], &y1[k], sizeof(double)) != 0) {
                fprintf(stderr, "interleaved instance differs from one alone at output %d\n", k);
                return 1;
            }
        release(a);
        release(b);
        release(alone);
    }
    c = instantiate(&H, "host");
    if (c == NULL) return fprintf(stderr, "instantiate failed\n"), 1;
    U = malloc((size_t)(steps > 0 ? steps : 1) * (size_t)(H.n_in > 0 ? H.n_in : 1) * sizeof(double));
    if (U == NULL) return fprintf(stderr, "out of memory\n"), 1;
    for (n = 0; n < steps; n++) inputs(&H, n, U + n * H.n_in); /* not timed */
    clock_gettime(CLOCK_MONOTONIC, &t0);
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c0);
    for (n = 0; n < steps; n++)
        if (step_on(&H, c, n, U + n * H.n_in, y)) return fprintf(stderr, "step %ld failed\n", n), 1;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c1);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    free(U);
    seconds = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    cpu = (double)(c1.tv_sec - c0.tv_sec) + 1e-9 * (double)(c1.tv_nsec - c0.tv_nsec);
    release(c);
    printf("ok steps=%ld ns_per_step=%.1f libpython=%d y=", steps,
           steps ? 1e9 * seconds / (double)steps : 0.0, libpython_mapped());
    for (k = 0; k < H.n_out; k++) printf("%s%.17g", k ? "," : "", y[k]);
    printf(" cpu_ns_per_step=%.1f\n", steps ? 1e9 * cpu / (double)steps : 0.0);
    return 0;
}
