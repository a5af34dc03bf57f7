/* The generic block interface of the native core (docs/design.md, "The native core").
 *
 * Every block of the catalogue (components/catalogue.py) that has a C implementation is one
 * BlockInfo: its name, the sizes of its flat arrays and two functions.  All values are
 * doubles:
 *
 *   p  the parameters, in the order of the FMU's model description (components.catalogue.
 *      variables: the parameter dataclass's flat names "M.x", "k1", ..., then
 *      "sample_period" for a fixed-step block); a Boolean is 0 or 1, an Integer a whole
 *      number, a parameter with choices (velocity_mode, feedback, discretization) the index
 *      of its choice in the Python tuple (<Block>_E_<param>_<choice> in the layout header);
 *   u  the inputs in the class's INPUTS order;
 *   y  the outputs in OUTPUTS order;
 *   x  the block's whole memory (states, the frame held, integrators, the outputs it holds)
 *      in the order of its state table (fmus/native/layout.py: STATES).
 *
 * The indices, the start values and the ranges are generated into <Block>_layout.h by
 * fmus/native/layout.py from the catalogue; nothing here restates them.
 *
 * Both functions return 0 on success; otherwise they write a one-line message (at most
 * msglen bytes with its NUL) naming the parameter or input in the Python blocks' words, and
 * leave x unchanged (a refused step is not taken).  The step is held to the Python block's
 * step bit for bit (same operations in the same order, compiled with -ffp-contract=off).
 */
#ifndef CONTOURING_BLOCK_H
#define CONTOURING_BLOCK_H

#include <stddef.h>

typedef struct BlockInfo {
    const char *name;   /* the catalogue name, e.g. "SlidingModeContour" */
    int np, nu, ny, nx; /* numbers of parameters, inputs, outputs, state elements (doubles) */
    /* start state and outputs at t = 0 from the parameters (checked against their ranges);
       0 ok, else a one-line message in msg */
    int (*init)(const double *p, double *x, double *y, char *msg, size_t msglen);
    /* one step of h seconds from t: reads p, u, x; writes x and y; 0 ok, else a message naming
       the variable (e.g. a NaN input) and x unchanged */
    int (*step)(const double *p, double *x, const double *u, double *y, double t, double h,
                char *msg, size_t msglen);
} BlockInfo;

/* Block B's BlockInfo, B_info, from its layout header's sizes and its file's init and step */
#define CORE_BLOCK_INFO(B)                                                                     \
    const BlockInfo B##_info = {#B, B##_NP, B##_NU, B##_NY, B##_NX, init, step}

extern const BlockInfo XYStage_info, AccelerationDOB_info, SlidingModeContour_info,
    CrossCoupledContour_info, VariableGainCrossCoupled_info, TaskFrameContour_info,
    PolarContour_info;

#endif
