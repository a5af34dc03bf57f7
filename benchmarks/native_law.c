/* The block's law alone, inside a native FMU's binary: the cost of BlockInfo.step without
 * the FMI layer, to split native_host.c's set + doStep + get into law and layer.
 *
 *   native_law LIBRARY STEPS
 *
 * dlopen the FMU's binary, take its `MODEL` (fmus/native/fmi/model.h), init the block at the
 * FMU's start values and step it STEPS times on native_host.c's inputs.  Prints one line:
 * "ok steps=N ns_per_step=T".  A table block (no BlockInfo: the player, RepetitiveControl)
 * prints "ok steps=0 ns_per_step=0".
 */
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "model.h"

int main(int argc, char **argv) {
    void *lib, *sym;
    const ModelDesc *m;
    double p[256], x[256], y[64], seconds, cpu, *U;
    char msg[512];
    long steps, n;
    int k;
    struct timespec t0, t1, c0, c1;
    if (argc != 3) return fprintf(stderr, "usage: native_law LIBRARY STEPS\n"), 2;
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL || (sym = dlsym(lib, "MODEL")) == NULL)
        return fprintf(stderr, "%s\n", dlerror()), 2;
    m = sym;
    steps = atol(argv[2]);
    if (m->block == NULL) return printf("ok steps=0 ns_per_step=0 cpu_ns_per_step=0\n"), 0;
    memcpy(p, m->p_start, (size_t)m->np * sizeof(double));
    if (m->block->init(p, x, y, msg, sizeof msg)) return fprintf(stderr, "%s\n", msg), 1;
    U = malloc((size_t)(steps > 0 ? steps : 1) * (size_t)(m->nu > 0 ? m->nu : 1) * sizeof(double));
    if (U == NULL) return fprintf(stderr, "out of memory\n"), 1;
    for (n = 0; n < steps; n++) /* native_host.c's inputs, not timed */
        for (k = 0; k < m->nu; k++)
            U[n * m->nu + k] = 1e-3 * sin(2.0 * 3.141592653589793 * (k + 1) * 5.0 * ((double)n * 1e-4));
    clock_gettime(CLOCK_MONOTONIC, &t0);
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c0);
    for (n = 0; n < steps; n++)
        if (m->block->step(p, x, U + n * m->nu, y, (double)n * 1e-4, 1e-4, msg, sizeof msg))
            return fprintf(stderr, "%s\n", msg), 1;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c1);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    free(U);
    seconds = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    cpu = (double)(c1.tv_sec - c0.tv_sec) + 1e-9 * (double)(c1.tv_nsec - c0.tv_nsec);
    printf("ok steps=%ld ns_per_step=%.1f cpu_ns_per_step=%.1f\n", steps,
           1e9 * seconds / (double)steps, 1e9 * cpu / (double)steps);
    return 0;
}
