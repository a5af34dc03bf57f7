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

long core_loop(const CoreLoopBlock *blocks, int n_blocks, int jacobi, long n_runs, double *sig,
               long n_sig, const double *ref, long n_feed, long ref_steps, const long *which,
               const long *end, long k0, long n_steps, double t0, double h, double *rec, long n_rec,
               const long *rec_slots, const long *cols, long rec_width, long n_keep,
               const long *keep_runs, double *keep_out, const long *keep_offsets, long keep_step,
               long n_keep_slots, const long *keep_slots, long *fail_step, int *fail_block,
               int *fail_nan, char *msgs, size_t msglen)
{
    double u_buf[CORE_LOOP_MAX_BLOCKS][CORE_LOOP_MAX_PORTS];
    long r, k, i, failed = 0, kept = 0;
    int b, j;
    if (n_blocks > CORE_LOOP_MAX_BLOCKS) {
        return -2;
    }
    for (b = 0; b < n_blocks; b++) {
        if (blocks[b].block->nu > CORE_LOOP_MAX_PORTS || blocks[b].block->ny > CORE_LOOP_MAX_PORTS) {
            return -2;
        }
    }
    for (r = 0; r < n_runs; r++) {
        double *s = sig + r * n_sig;
        const double *rows = ref + which[r] * ref_steps * n_feed;
        int keep_this = kept < n_keep && keep_runs[kept] == r;
        long stop = end != NULL && end[r] < k0 + n_steps ? end[r] : k0 + n_steps;
        if (fail_step[r] >= 0) { /* stopped in an earlier call */
            kept += keep_this;
            failed++;
            continue;
        }
        for (k = k0; k < stop; k++) { /* to the end of its reference (the batch's padding) */
            const double t = t0 + (double)k * h;
            int bad = -1, nan = 0;
            char *msg = msgs + r * (long)msglen;
            memcpy(s, rows + k * n_feed, (size_t)n_feed * sizeof(double));
            if (jacobi) {
                for (b = 0; b < n_blocks; b++) {
                    const CoreLoopBlock *B = blocks + b;
                    for (j = 0; j < B->block->nu; j++) {
                        u_buf[b][j] = s[B->inputs[j]];
                    }
                }
                for (b = 0; b < n_blocks && bad < 0; b++) {
                    const CoreLoopBlock *B = blocks + b;
                    if (B->block->step(B->p + r * B->p_stride, B->x + r * B->block->nx, u_buf[b],
                                       s + B->out, t, h, msg, msglen)) {
                        bad = b;
                    }
                }
                for (b = 0; b < n_blocks && bad < 0; b++) {
                    if (has_nan(s + blocks[b].out, blocks[b].block->ny)) {
                        bad = b;
                        nan = 1;
                    }
                }
            } else {
                for (b = 0; b < n_blocks && bad < 0; b++) {
                    const CoreLoopBlock *B = blocks + b;
                    double y[CORE_LOOP_MAX_PORTS];
                    for (j = 0; j < B->block->nu; j++) {
                        u_buf[0][j] = s[B->inputs[j]];
                    }
                    if (B->block->step(B->p + r * B->p_stride, B->x + r * B->block->nx, u_buf[0],
                                       y, t, h, msg, msglen)) {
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
                fail_step[r] = k;
                fail_block[r] = bad;
                fail_nan[r] = nan;
                failed++;
                break;
            }
            for (i = 0; i < n_rec; i++) {
                rec[((k - k0) * n_rec + i) * rec_width + cols[r]] = s[rec_slots[i]];
            }
            if (keep_this) {
                double *out = keep_out + keep_offsets[kept] + (k - k0) * keep_step;
                for (i = 0; i < n_keep_slots; i++) {
                    out[i] = s[keep_slots[i]];
                }
            }
        }
        kept += keep_this;
    }
    return failed;
}
