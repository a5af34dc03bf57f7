/* The plan-driven loop of the native core: every block of a loop stepped for many steps of
 * many runs in one call (docs/design.md, "The backends on the core").
 *
 * The plan is the master's (orchestration/engines/plan.py): one signal vector per run (the
 * fed reference signals first, then each block's outputs in the order, a constant zero last),
 * and per block the slots its inputs read and the first slot of its outputs.  A step is the
 * master's (orchestration/engines/master.py): the reference row written into the vector, then
 * Gauss-Seidel (each block reads the vector as it is when its turn comes, steps, its outputs
 * are checked for NaN as the master checks them and written) or Jacobi (every block reads
 * first, then all step, then their outputs are checked and written).  The recording is an
 * observer: after each step the slots asked for are copied out (for every run, and the whole
 * vector of the runs kept).  No arithmetic happens here but the NaN test, so a run's bits are
 * the blocks' own. */
#include <string.h>

#include "core.h"

/* the sum the master's NaN test takes (Python's sum of floats, left to right) */
static int has_nan(const double *y, int n)
{
    double total = 0.0;
    int i;
    for (i = 0; i < n; i++) {
        total = total + y[i];
    }
    return total != total;
}

long core_loop(const CoreLoop *L, const CoreLoopCall *C)
{
    double u_buf[CORE_LOOP_MAX_BLOCKS][CORE_LOOP_MAX_PORTS];
    const double t0 = C->t0, h = C->h; /* read once: the signal writes are doubles too */
    long r, k, i, failed = 0, kept = 0;
    int b, j;
    if (L->n_blocks > CORE_LOOP_MAX_BLOCKS) {
        return -2;
    }
    for (b = 0; b < L->n_blocks; b++) {
        const BlockInfo *block = L->blocks[b].block;
        if (block->nu > CORE_LOOP_MAX_PORTS || block->ny > CORE_LOOP_MAX_PORTS) {
            return -2;
        }
    }
    for (r = 0; r < L->n_runs; r++) {
        double *s = L->sig + r * L->n_sig;
        const double *rows = C->ref + C->which[r] * C->ref_steps * C->n_feed;
        int keep_this = kept < C->n_keep && C->keep_runs[kept] == r;
        const long last = C->k0 + C->n_steps;
        long stop = C->end != NULL && C->end[r] < last ? C->end[r] : last;
        if (L->fail_step[r] >= 0) { /* stopped in an earlier call */
            kept += keep_this;
            failed++;
            continue;
        }
        for (k = C->k0; k < stop; k++) { /* to the end of its reference (the batch's padding) */
            const double t = t0 + (double)k * h;
            int bad = -1, nan = 0;
            char *msg = L->msgs + r * (long)L->msglen;
            memcpy(s, rows + k * C->n_feed, (size_t)C->n_feed * sizeof(double));
            if (L->jacobi) {
                for (b = 0; b < L->n_blocks; b++) {
                    const CoreLoopBlock *B = L->blocks + b;
                    for (j = 0; j < B->block->nu; j++) {
                        u_buf[b][j] = s[B->inputs[j]];
                    }
                }
                for (b = 0; b < L->n_blocks && bad < 0; b++) {
                    const CoreLoopBlock *B = L->blocks + b;
                    if (B->block->step(B->p + r * B->p_stride, B->x + r * B->block->nx, u_buf[b],
                                       s + B->out, t, h, msg, L->msglen)) {
                        bad = b;
                    }
                }
                for (b = 0; b < L->n_blocks && bad < 0; b++) {
                    if (has_nan(s + L->blocks[b].out, L->blocks[b].block->ny)) {
                        bad = b;
                        nan = 1;
                    }
                }
            } else {
                for (b = 0; b < L->n_blocks && bad < 0; b++) {
                    const CoreLoopBlock *B = L->blocks + b;
                    double y[CORE_LOOP_MAX_PORTS];
                    for (j = 0; j < B->block->nu; j++) {
                        u_buf[0][j] = s[B->inputs[j]];
                    }
                    if (B->block->step(B->p + r * B->p_stride, B->x + r * B->block->nx, u_buf[0],
                                       y, t, h, msg, L->msglen)) {
                        bad = b;
                    } else {
                        memcpy(s + B->out, y, (size_t)B->block->ny * sizeof(double));
                        if (has_nan(y, B->block->ny)) { /* kept in s: the message names them */
                            bad = b;
                            nan = 1;
                        }
                    }
                }
            }
            if (bad >= 0) {
                L->fail_step[r] = k;
                L->fail_block[r] = bad;
                L->fail_nan[r] = nan;
                failed++;
                break;
            }
            for (i = 0; i < C->n_rec; i++) {
                const long at = ((k - C->k0) * C->n_rec + i) * C->rec_width + C->cols[r];
                C->rec[at] = s[C->rec_slots[i]];
            }
            if (keep_this) {
                double *out = C->keep_out + C->keep_offsets[kept] + (k - C->k0) * C->keep_step;
                for (i = 0; i < C->n_keep_slots; i++) {
                    out[i] = s[C->keep_slots[i]];
                }
            }
        }
        kept += keep_this;
    }
    return failed;
}

size_t core_loop_sizeof(int which)
{
    return which == 0 ? sizeof(CoreLoopBlock) : which == 1 ? sizeof(CoreLoop)
           : which == 2 ? sizeof(CoreLoopCall) : 0;
}
