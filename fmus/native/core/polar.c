/* PolarContour: the polar contour controller after ref. [11] (components/polar.py: polar_step),
 * a PID on the radial error r - R about a given centre pushing along the radial direction,
 * which is held at the centre (none before the first: zero outputs).  The operations are the
 * Python's, in its order. */
#include <math.h>

#include "block.h"
#include "common.h"
#include "PolarContour_layout.h"

#define P(name) p[PolarContour_P_##name]
#define U(name) u[PolarContour_U_##name]
#define X(name) x[PolarContour_X_##name]

static const CoreParamTable TABLE = CORE_TABLE(PolarContour);

static int init(const double *p, double *x, double *y, char *msg, size_t msglen)
{
    return core_init_zero(&TABLE, p, PolarContour_NX, x, PolarContour_NY, y, msg,
                          msglen); /* no direction, an empty integrator, zero outputs */
}

static int step(const double *p, double *x, const double *u, double *y, double t, double h,
                char *msg, size_t msglen)
{
    double ux = X(u_r_x), uy = X(u_r_y), dx, dy, r, e, rate, v, summed;
    int fresh;
    (void)t;
    if (core_check_call(h, PolarContour_NU, PolarContour_U_NAMES, u, msg, msglen)) {
        return 1;
    }
    dx = U(q_x) - P(centre_x);
    dy = U(q_y) - P(centre_y);
    r = core_hypot(dx, dy);
    fresh = r > 0.0;
    core_hold_direction(fresh, dx, dy, r, &ux, &uy);
    e = r - P(R);
    rate = ux * U(v_x) + uy * U(v_y); /* dr/dt */
    v = core_pid(P(Kp), P(Ki), P(Kd), X(integral), e, rate, h, &summed);
    if (isnan(r)) {
        return core_fail(msg, msglen, "input 'q' is NaN");
    }
    if (fresh || X(has_frame) != 0.0) {
        if (isnan(rate)) {
            return core_fail(msg, msglen, "input 'v' is NaN");
        }
        if (P(enabled) != 0.0) {
            X(i_c_x) = -v * ux;
            X(i_c_y) = -v * uy;
        }
        X(integral) = summed; /* no direction yet: nothing integrated, the outputs kept */
        X(e_r) = e;
        X(has_frame) = 1.0;
    }
    X(u_r_x) = ux;
    X(u_r_y) = uy;
    core_copy(x + PolarContour_X_HELD_Y, y, PolarContour_NY);
    return 0;
}

CORE_BLOCK_INFO(PolarContour);
