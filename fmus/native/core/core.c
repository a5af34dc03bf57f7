/* The blocks of the core as one library (libcontouring_core): look a block up by its name
 * and step many runs of one block in one call (a run's p, x, u, y rows of flat arrays). */
#include <string.h>

#include "block.h"
#include "core.h"

static const BlockInfo *const BLOCKS[] = {
    &XYStage_info,          &AccelerationDOB_info,          &SlidingModeContour_info,
    &CrossCoupledContour_info, &VariableGainCrossCoupled_info, &TaskFrameContour_info,
    &PolarContour_info,
};

int core_block_count(void)
{
    return (int)(sizeof BLOCKS / sizeof BLOCKS[0]);
}

const BlockInfo *core_block_at(int index)
{
    return index >= 0 && index < core_block_count() ? BLOCKS[index] : NULL;
}

const BlockInfo *core_block(const char *name)
{
    int i;
    for (i = 0; i < core_block_count(); i++) {
        if (strcmp(BLOCKS[i]->name, name) == 0) {
            return BLOCKS[i];
        }
    }
    return NULL;
}

long core_step_many(const BlockInfo *block, long n, const double *p, long p_stride,
                    long p_repeat, double *x, const double *u, double *y, double t, double h,
                    char *msg, size_t msglen)
{
    long r;
    for (r = 0; r < n; r++) {
        if (block->step(p + (r / p_repeat) * p_stride, x + r * block->nx, u + r * block->nu,
                        y + r * block->ny, t, h, msg, msglen)) {
            return r;
        }
    }
    return -1;
}
