/* SlidingModeContour: the sliding-mode contour controller, Eqs. 15 and 24-28
 * (components/contour.py: contour_step): the frame of Eq. 15 held below v_min (none before the
 * first: zero outputs), the reaching law |s|^alpha sgn(s) with its length unit, enabled false
 * (estimates only).  The operations are the Python's, in its order. */
#include <math.h>

#include "block.h"
#include "common.h"
#include "SlidingModeContour_layout.h"

#define P(name) p[SlidingModeContour_P_##name]
#define U(name) (u + SlidingModeContour_U_##name)
#define X(name) x[SlidingModeContour_X_##name]

static const CoreParamTable TABLE = CORE_TABLE(SlidingModeContour);
CORE_FRAME_FIRST(SlidingModeContour);

/* Eq. 27's |s|^alpha sgn(s) of s [m/s] in length_unit/s (components.contour._reaching) */
static double reaching(double s, double alpha, double unit)
{
    if (unit != 1.0) {
        s = s / unit;
    }
    if (alpha != 1.0) {
        s = copysign(core_pow(fabs(s), alpha), s);
    }
    return s;
}

static int init(const double *p, double *x, double *y, char *msg, size_t msglen)
{
    return core_init_zero(&TABLE, p, SlidingModeContour_NX, x, SlidingModeContour_NY, y, msg,
                          msglen); /* no frame yet, zero outputs */
}

static int step(const double *p, double *x, const double *u, double *y, double t, double h,
                char *msg, size_t msglen)
{
    double has_frame = X(has_frame), nx = X(n_x), ny = X(n_y), speed, e[4], sn, st, ic_n, ic_t;
    double i_cx = X(i_c_x), i_cy = X(i_c_y);
    (void)t;
    if (core_check_call(h, SlidingModeContour_NU, SlidingModeContour_U_NAMES, u, msg, msglen)) {
        return 1;
    }
    core_frame_step(P(v_min), U(q_ref_x), U(v_ref_x), U(q_x), U(v_x), &has_frame, &nx, &ny, &speed,
                    e); /* Eqs. 15, 24, 25 */
    sn = P(C11) * e[0] + e[2]; /* Eq. 26 */
    st = P(C22) * e[1] + e[3];
    if (P(alpha) == 1.0 && P(length_unit) == 1.0) { /* Eq. 27 as printed: s itself */
        ic_n = -P(k1) * sn;
        ic_t = -P(k2) * st;
    } else {
        ic_n = -P(k1) * reaching(sn, P(alpha), P(length_unit));
        ic_t = -P(k2) * reaching(st, P(alpha), P(length_unit));
    }
    if (has_frame != 0.0 && P(enabled) != 0.0) {
        core_frame_back(nx, ny, ic_n, ic_t, &i_cx, &i_cy); /* Eq. 28 */
    }
    if (isnan(speed)) {
        return core_fail(msg, msglen, "input 'v_ref' is NaN");
    }
    if (has_frame != 0.0) {
        if (isnan(sn) || isnan(st)) {
            return core_fail(msg, msglen, "contour controller input is NaN (q, v or q_ref)");
        }
        X(e_n) = e[0]; /* no frame yet: the outputs of the last step are kept */
        X(e_t) = e[1];
        X(s_n) = sn;
        X(s_t) = st;
    }
    core_frame_keep(x, has_frame, nx, ny, SlidingModeContour_X_i_c_x, i_cx, i_cy,
                    SlidingModeContour_X_HELD_Y, y, SlidingModeContour_NY);
    return 0;
}

CORE_BLOCK_INFO(SlidingModeContour);
