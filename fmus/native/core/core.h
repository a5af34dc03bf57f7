/* The library's own entry points beside the blocks' BlockInfo (core.c). */
#ifndef CONTOURING_CORE_H
#define CONTOURING_CORE_H

#include <stddef.h>

#include "block.h"

/* the number of blocks, the index-th (NULL out of range), the one named name (NULL: none) */
int core_block_count(void);
const BlockInfo *core_block_at(int index);
const BlockInfo *core_block(const char *name);

/* One step of n runs of block: run r reads p + (r / p_repeat) * p_stride (p_stride 0: all
   runs share one parameter row; p_repeat > 1: each row serves p_repeat consecutive runs, the
   linearization's perturbed copies of one configuration) and u + r * nu, writes x + r * nx
   and y + r * ny.  Returns -1 when every run stepped, else the first run refused (its message
   in msg; the runs before it stepped, it and those after it did not). */
long core_step_many(const BlockInfo *block, long n, const double *p, long p_stride,
                    long p_repeat, double *x, const double *u, double *y, double t, double h,
                    char *msg, size_t msglen);

/* The plan-driven loop (loop.c): the blocks of a loop in their order, each with its
   parameters (run r's row at p + r * p_stride; p_stride 0: shared), its state (run r's row of
   nx doubles at x + r * nx), the signal slots its inputs read and the first slot of its
   outputs. */
#define CORE_LOOP_MAX_BLOCKS 16
#define CORE_LOOP_MAX_PORTS 64
typedef struct CoreLoopBlock {
    const BlockInfo *block;
    const double *p;
    long p_stride;
    double *x;
    const long *inputs;
    long out;
} CoreLoopBlock;

/* One loop of n_runs runs (Gauss-Seidel, or Jacobi when jacobi is 1): its n_blocks blocks in
   their order, each run one signal vector of n_sig doubles at sig + r * n_sig (the feed's
   n_feed signals first, the constant zero last); a run refused by a block (its message at
   msgs + r * msglen) or with a NaN output (fail_nan[r] = 1) stops: fail_step[r] = k,
   fail_block[r] = the block's index; a run with fail_step[r] >= 0 on entry is not stepped. */
typedef struct CoreLoop {
    const CoreLoopBlock *blocks;
    int n_blocks, jacobi;
    long n_runs;
    double *sig;
    long n_sig;
    long *fail_step;
    int *fail_block, *fail_nan;
    char *msgs;
    size_t msglen;
} CoreLoop;

/* One call of core_loop: steps k0 .. k0 + n_steps - 1.  Run r is fed row k of its reference,
   ref + (which[r] * ref_steps + k) * n_feed, at t = t0 + k h, while k < end[r] (end NULL:
   every step; a run past its end is not stepped and writes nothing).  After step k the slots
   rec_slots[0 .. n_rec) of run r go to rec[((k - k0) * n_rec + i) * rec_width + cols[r]],
   and, for the kept runs (keep_runs[0 .. n_keep), ascending), keep_slots[0 .. n_keep_slots)
   to keep_out + keep_offsets[j] + (k - k0) * keep_step. */
typedef struct CoreLoopCall {
    const double *ref;
    long n_feed, ref_steps;
    const long *which, *end;
    long k0, n_steps;
    double t0, h;
    double *rec;
    long n_rec;
    const long *rec_slots, *cols;
    long rec_width, n_keep;
    const long *keep_runs;
    double *keep_out;
    const long *keep_offsets;
    long keep_step, n_keep_slots;
    const long *keep_slots;
} CoreLoopCall;

/* One call of the loop (above).  Returns the number of runs stopped so far, or -2 for a loop
   beyond CORE_LOOP_MAX_BLOCKS or CORE_LOOP_MAX_PORTS. */
long core_loop(const CoreLoop *loop, const CoreLoopCall *call);
/* sizeof CoreLoopBlock (which 0), CoreLoop (1), CoreLoopCall (2): the ctypes side checks its
   structures against them at load */
size_t core_loop_sizeof(int which);

#endif
