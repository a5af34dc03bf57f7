/* TaskFrameContour: the task-frame contour controller after refs. [9], [10]
 * (components/taskframe.py: task_frame_step): a PID on each of e_n, e_t (Eq. 24) with the
 * curvature feed-forward along the normal, mapped back with J^T (Eq. 28); the frame of Eq. 15
 * held below v_min.  The operations are the Python's, in its order. */
#include <math.h>

#include "block.h"
#include "common.h"
#include "TaskFrameContour_layout.h"

#define P(name) p[TaskFrameContour_P_##name]
#define U(name) (u + TaskFrameContour_U_##name)
#define X(name) x[TaskFrameContour_X_##name]

static const CoreParamTable TABLE = CORE_TABLE(TaskFrameContour);
CORE_FRAME_FIRST(TaskFrameContour);

static int init(const double *p, double *x, double *y, char *msg, size_t msglen)
{
    return core_init_zero(&TABLE, p, TaskFrameContour_NX, x, TaskFrameContour_NY, y, msg,
                          msglen); /* no frame, empty integrators, zero outputs */
}

static int step(const double *p, double *x, const double *u, double *y, double t, double h,
                char *msg, size_t msglen)
{
    double has_frame = X(has_frame), nx = X(n_x), ny = X(n_y), speed, e[4];
    double u_n, u_t, sum_n, sum_t, a_n, ic_n, ic_t, i_cx = X(i_c_x), i_cy = X(i_c_y);
    (void)t;
    if (core_check_call(h, TaskFrameContour_NU, TaskFrameContour_U_NAMES, u, msg, msglen)) {
        return 1;
    }
    core_frame_step(P(v_min), U(q_ref_x), U(v_ref_x), U(q_x), U(v_x), &has_frame, &nx, &ny, &speed,
                    e); /* Eqs. 15, 24, 25 */
    u_n = core_pid(P(Kp_n), P(Ki_n), P(Kd_n), X(integral_n), e[0], e[2], h, &sum_n);
    u_t = core_pid(P(Kp_t), P(Ki_t), P(Kd_t), X(integral_t), e[1], e[3], h, &sum_t);
    a_n = nx * *U(a_ref_x) + ny * *U(a_ref_y); /* the reference's normal acceleration */
    ic_n = P(Kff) * a_n - u_n;
    ic_t = -u_t;
    if (has_frame != 0.0 && P(enabled) != 0.0) {
        core_frame_back(nx, ny, ic_n, ic_t, &i_cx, &i_cy); /* J^T */
    }
    if (isnan(speed)) {
        return core_fail(msg, msglen, "input 'v_ref' is NaN");
    }
    if (has_frame != 0.0) { /* no frame yet: nothing integrated, the outputs kept */
        if (isnan(e[0]) || isnan(e[1]) || isnan(e[2] + e[3] + a_n)) {
            return core_fail(msg, msglen, "contour controller input is NaN (q, v, q_ref or a_ref)");
        }
        X(integral_n) = sum_n;
        X(integral_t) = sum_t;
        X(e_n) = e[0];
        X(e_t) = e[1];
    }
    core_frame_keep(x, has_frame, nx, ny, TaskFrameContour_X_i_c_x, i_cx, i_cy,
                    TaskFrameContour_X_HELD_Y, y, TaskFrameContour_NY);
    return 0;
}

CORE_BLOCK_INFO(TaskFrameContour);
