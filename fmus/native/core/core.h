/* The library's own entry points beside the blocks' BlockInfo (core.c). */
#ifndef CONTOURING_CORE_H
#define CONTOURING_CORE_H

#include <stddef.h>

#include "block.h"

/* the number of blocks, the index-th (NULL out of range), the one named name (NULL: none) */
int core_block_count(void);
const BlockInfo *core_block_at(int index);
const BlockInfo *core_block(const char *name);

/* One step of n runs of block: run r reads p + r * p_stride (p_stride 0: all runs share one
   parameter row) and u + r * nu, writes x + r * nx and y + r * ny.  Returns -1 when every run
   stepped, else the first run refused (its message in msg; the runs before it stepped, it and
   those after it did not). */
long core_step_many(const BlockInfo *block, long n, const double *p, long p_stride, double *x,
                    const double *u, double *y, double t, double h, char *msg, size_t msglen);

#endif
