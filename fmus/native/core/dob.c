/* AccelerationDOB: the acceleration controller with disturbance observer, Eqs. 19-23 and 29
 * (components/dob.py: dob_axis_step, observer_coefficients), both readings of Eq. 21
 * (parameter feedback), both discretizations of the observer and the observer switched off.
 * The operations are the Python's, in its order. */
#include <math.h>

#include "block.h"
#include "common.h"
#include "AccelerationDOB_layout.h"

#define AX(name) (axis ? AccelerationDOB_P_##name##_y : AccelerationDOB_P_##name##_x)
#define U(name) (axis ? AccelerationDOB_U_##name##_y : AccelerationDOB_U_##name##_x)

static const CoreParamTable TABLE = CORE_TABLE(AccelerationDOB);

static int init(const double *p, double *x, double *y, char *msg, size_t msglen)
{
    return core_init_zero(&TABLE, p, AccelerationDOB_NX, x, AccelerationDOB_NY, y, msg, msglen); /* the observer re-armed */
}

static int step(const double *p, double *x, const double *u, double *y, double t, double h,
                char *msg, size_t msglen)
{
    const int cascaded = p[AccelerationDOB_P_feedback] == AccelerationDOB_E_feedback_cascaded;
    const int dob = p[AccelerationDOB_P_dob] != 0.0;
    const int started = x[AccelerationDOB_X_started] != 0.0;
    double decay, L, w_next[2], i[2], i_dis_hat[2];
    int axis;
    (void)t;
    if (core_check_call(h, AccelerationDOB_NU, AccelerationDOB_U_NAMES, u, msg, msglen)) {
        return 1;
    }
    /* observer_coefficients: (e^{-g h}, L) */
    decay = exp(-p[AccelerationDOB_P_g] * h);
    L = p[AccelerationDOB_P_discretization] == AccelerationDOB_E_discretization_zoh
        ? (1.0 - decay) / h : p[AccelerationDOB_P_g];
    for (axis = 0; axis < 2; axis++) {
        const double c = p[AX(Mn)] / p[AX(Ktn)], Kp = p[AX(Kp)], Kv = p[AX(Kv)];
        const double v = u[U(v)];
        const double e_p = u[U(q)] - u[U(q_ref)]; /* Eq. 19 */
        const double e_v = v - u[U(v_ref)];       /* Eq. 20 */
        const double a_des = cascaded ? u[U(a_ref)] - Kv * (e_v + Kp * e_p)  /* Eq. 21 */
                                      : u[U(a_ref)] - Kv * e_v - Kp * e_p;
        const double Lcv = L * c * v;
        const double w = started ? x[AccelerationDOB_X_w_x + axis] : Lcv; /* a zero estimate */
        i_dis_hat[axis] = dob ? w - Lcv : 0.0;                            /* Eq. 22 */
        i[axis] = c * a_des + i_dis_hat[axis] + u[U(i_c)];                /* Eqs. 23, 29 */
        w_next[axis] = decay * w + (1.0 - decay) * (i[axis] + Lcv);
        if (isnan(i[axis])) {
            return core_fail(msg, msglen, "output 'i.%s' is NaN: check the inputs",
                             axis ? "y" : "x");
        }
    }
    for (axis = 0; axis < 2; axis++) {
        x[AccelerationDOB_X_w_x + axis] = w_next[axis];
        y[AccelerationDOB_Y_i_x + axis] = i[axis];
        y[AccelerationDOB_Y_i_dis_hat_x + axis] = i_dis_hat[axis];
    }
    x[AccelerationDOB_X_started] = 1.0;
    return 0;
}

CORE_BLOCK_INFO(AccelerationDOB);
