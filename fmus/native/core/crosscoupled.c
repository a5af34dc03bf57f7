/* CrossCoupledContour: Koren's cross-coupled contour controller (components/crosscoupled.py:
 * cross_coupled_step), a PID on eps = -Cx e_x + Cy e_y distributed back with (Cx, -Cy); the
 * direction of Eq. 15 held below v_min.  The law, with a curvature, serves the variable-gain
 * block too (variablegain.c).  The operations are the Python's, in its order. */
#include <math.h>
#include <string.h>

#include "block.h"
#include "common.h"
#include "crosscoupled.h"
#include "CrossCoupledContour_layout.h"

static const CoreParamTable TABLE = CORE_TABLE(CrossCoupledContour);
CORE_CROSS_COUPLED_LAYOUT(CrossCoupledContour);

void core_cross_coupled_step(const double *gains, double h, double kappa, const double *q_ref,
                             const double *v_ref, const double *q, const double *v,
                             CrossCoupledState *s, double *speed, double *rate)
{
    const double Kp = gains[0], Ki = gains[1], Kd = gains[2], enabled = gains[3];
    double has_frame = s->has_frame, nx = s->nx, ny = s->ny, ex, ey, cx, cy, e, u, summed;
    core_path_frame(gains[4], v_ref[0], v_ref[1], &has_frame, &nx, &ny, speed); /* Eq. 15 */
    ex = q[0] - q_ref[0]; /* Eq. 19 */
    ey = q[1] - q_ref[1];
    cx = nx + 0.5 * kappa * ex;  /* sin(theta) (+ Koren and Lo's curvature term) */
    cy = -ny - 0.5 * kappa * ey; /* cos(theta) */
    e = -cx * ex + cy * ey;
    *rate = -cx * (v[0] - v_ref[0]) + cy * (v[1] - v_ref[1]); /* Eq. 20, coefficients frozen */
    u = core_pid(Kp, Ki, Kd, s->integral, e, *rate, h, &summed);
    if (has_frame != 0.0 && enabled != 0.0) {
        s->i_cx = cx * u;
        s->i_cy = -cy * u;
    }
    if (has_frame != 0.0) { /* no frame yet: nothing integrated, the outputs kept */
        s->integral = summed;
        s->eps = e;
    }
    s->has_frame = has_frame;
    s->nx = nx;
    s->ny = ny;
}

int core_cross_coupled_check(const CrossCoupledState *s, double speed, double rate,
                             const char *nan_inputs, char *msg, size_t msglen)
{
    if (isnan(speed)) {
        return core_fail(msg, msglen, "input 'v_ref' is NaN");
    }
    if (s->has_frame != 0.0 && (isnan(s->eps) || isnan(rate))) {
        return core_fail(msg, msglen, "contour controller input is NaN (%s)", nan_inputs);
    }
    return 0;
}

static int init(const double *p, double *x, double *y, char *msg, size_t msglen)
{
    return core_init_zero(&TABLE, p, CrossCoupledContour_NX, x, CrossCoupledContour_NY, y, msg, msglen); /* no frame, an empty integrator */
}

#define U(name) (u + CrossCoupledContour_U_##name##_x)

static int step(const double *p, double *x, const double *u, double *y, double t, double h,
                char *msg, size_t msglen)
{
    CrossCoupledState s;
    double speed, rate;
    (void)t;
    if (core_check_call(h, CrossCoupledContour_NU, CrossCoupledContour_U_NAMES, u, msg, msglen)) {
        return 1;
    }
    memcpy(&s, x, sizeof s);
    core_cross_coupled_step(p, h, 0.0, U(q_ref), U(v_ref), U(q), U(v), &s, &speed, &rate);
    if (core_cross_coupled_check(&s, speed, rate, "q, v or q_ref", msg, msglen)) {
        return 1;
    }
    memcpy(x, &s, sizeof s);
    core_copy(x + CrossCoupledContour_X_HELD_Y, y, CrossCoupledContour_NY);
    return 0;
}

CORE_BLOCK_INFO(CrossCoupledContour);
