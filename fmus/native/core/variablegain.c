/* VariableGainCrossCoupled: Koren and Lo's variable-gain cross-coupled controller
 * (components/variablegain.py: path_curvature, variable_gain_step): the signed curvature
 * (v x a) / |v|^3 of the reference, held below v_min, in the cross-coupled law of
 * crosscoupled.c.  The operations are the Python's, in its order. */
#include <math.h>
#include <string.h>

#include "block.h"
#include "common.h"
#include "crosscoupled.h"
#include "VariableGainCrossCoupled_layout.h"

#define U(name) (u + VariableGainCrossCoupled_U_##name##_x)

static const CoreParamTable TABLE = CORE_TABLE(VariableGainCrossCoupled);
CORE_CROSS_COUPLED_LAYOUT(VariableGainCrossCoupled);

static int init(const double *p, double *x, double *y, char *msg, size_t msglen)
{
    return core_init_zero(&TABLE, p, VariableGainCrossCoupled_NX, x, VariableGainCrossCoupled_NY, y, msg, msglen); /* no frame, zero curvature */
}

static int step(const double *p, double *x, const double *u, double *y, double t, double h,
                char *msg, size_t msglen)
{
    static const char nan_inputs[] = "q, v, q_ref or a_ref";
    const double *v = U(v_ref), *a = U(a_ref);
    CrossCoupledState s;
    double speed, rate, kappa = x[VariableGainCrossCoupled_X_kappa];
    (void)t;
    if (core_check_call(h, VariableGainCrossCoupled_NU, VariableGainCrossCoupled_U_NAMES, u, msg,
                        msglen)) {
        return 1;
    }
    /* path_curvature: renewed where the reference speed is at least v_min */
    speed = core_hypot(v[0], v[1]);
    if (speed >= p[VariableGainCrossCoupled_P_v_min]) {
        kappa = (v[0] * a[1] - v[1] * a[0]) / (speed * speed * speed);
    }
    memcpy(&s, x, sizeof s);
    core_cross_coupled_step(p, h, kappa, U(q_ref), v, U(q), U(v), &s, &speed, &rate);
    if (s.has_frame != 0.0 && isnan(kappa)) {
        return core_fail(msg, msglen, "contour controller input is NaN (%s)", nan_inputs);
    }
    if (core_cross_coupled_check(&s, speed, rate, nan_inputs, msg, msglen)) {
        return 1;
    }
    memcpy(x, &s, sizeof s);
    x[VariableGainCrossCoupled_X_kappa] = kappa;
    core_copy(x + VariableGainCrossCoupled_X_HELD_Y, y, VariableGainCrossCoupled_NY);
    return 0;
}

CORE_BLOCK_INFO(VariableGainCrossCoupled);
