/* XYStage: the two-axis linear-motor stage of Eq. 18 with its measurement chain
 * (components/stage.py: axis_step, LinearMotorAxis; components/friction.py: lugre_advance).
 *
 * Per axis: the amplifier's limit, the constant-force sub-steps with the disturbance (LuGre
 * friction, force ripple, bias) at the predicted mid-sub-step state, the encoder's
 * quantization and the velocity measurement (filtered difference or the true velocity).
 * The operations are the Python's, in its order. */
#include <math.h>

#include "block.h"
#include "common.h"
#include "XYStage_layout.h"

#define TWO_PI (2.0 * 3.141592653589793) /* components.stage.TWO_PI = 2.0 * math.pi */
#define AX(name) (axis ? XYStage_P_##name##_y : XYStage_P_##name##_x)
#define NX_AXIS (XYStage_X_q_y - XYStage_X_q_x)

static const CoreParamTable TABLE = CORE_TABLE(XYStage);

/* The LuGre sub-step of components.friction.lugre_advance: the bristle state z0 advanced
   exactly over dt at the frozen velocity v; returns the sub-step mean force, *z1 the state. */
static double lugre_advance(double z0, double v, double dt, double Fc, double dF, double inv_vs2,
                            double s0, double s1, double s2, double *z1)
{
    double g = Fc + dF * exp(-v * v * inv_vs2);
    if (g > 0.0 && v != 0.0) { /* sliding or pre-sliding */
        double zss = copysign(g / s0, v);
        *z1 = zss + (z0 - zss) * exp(-(s0 * fabs(v) / g) * dt);
    } else { /* at rest the state is kept; with no friction level the bristles relax */
        *z1 = v == 0.0 ? z0 : 0.0;
    }
    return 0.5 * s0 * (z0 + *z1) + s1 * (*z1 - z0) / dt + s2 * v;
}

/* One sample of one axis (components.stage.axis_step with floats): s = {q, v, a, z, q_meas,
   v_meas} advanced in place; *F_dis the mean disturbance, returns the current applied. */
static double axis_step(const double *p, int axis, double *s, double i, double h)
{
    const double Kt = p[AX(Kt)], inv_m = 1.0 / p[AX(M)], i_max = p[AX(i_max)];
    const int friction = p[AX(friction)] != 0.0;
    const double Fc = p[AX(Fc)], dF = p[AX(Fs)] - p[AX(Fc)], vs = p[AX(vs)];
    const double inv_vs2 = 1.0 / (vs * vs);
    const double s0 = p[AX(sigma0)], s1 = p[AX(sigma1)], s2 = p[AX(sigma2)];
    const double ripple = p[AX(ripple_amplitude)], pitch = p[AX(ripple_pitch)];
    const double phase = p[AX(ripple_phase)], F_bias = p[AX(F_bias)];
    const double resolution = p[AX(resolution)];
    const int disturbed = friction || ripple > 0.0 || F_bias != 0.0;
    const int n = disturbed ? (int)p[XYStage_P_n_substeps] : 1;
    const double alpha = 1.0 - exp(-(TWO_PI * p[XYStage_P_velocity_cutoff]) * h);
    double q = s[0], v = s[1], a = s[2], z = s[3], q_meas = s[4], v_meas = s[5];
    double force, dt, F_sum = 0.0, q_new, v_new;
    int j;
    if (i > i_max || i < -i_max) { /* the amplifier's limit */
        i = i > i_max ? i_max : -i_max;
    }
    force = Kt * i;
    dt = h / n;
    for (j = 0; j < n; j++) {
        /* the disturbance at the predicted mid-sub-step state (F_l = 0 with none) */
        double F_l = F_bias, a_new;
        if (friction) {
            double z_new, F_f = lugre_advance(z, v + 0.5 * a * dt, dt, Fc, dF, inv_vs2, s0, s1, s2,
                                              &z_new);
            F_l = F_l + F_f;
            z = z_new;
        }
        if (ripple > 0.0) {
            F_l = F_l + ripple * sin(TWO_PI * (q + 0.5 * v * dt) / pitch + phase);
        }
        a_new = (force - F_l) * inv_m;
        F_sum = F_sum + F_l;
        q = q + (v + 0.5 * a_new * dt) * dt;
        v = v + a_new * dt;
        a = a_new;
    }
    q_new = resolution != 0.0 ? core_round(q / resolution) * resolution : q; /* the encoder */
    if (p[XYStage_P_velocity_mode] == XYStage_E_velocity_mode_ideal) {
        v_new = v;
    } else {
        v_new = v_meas + alpha * ((q_new - q_meas) / h - v_meas);
    }
    s[0] = q;
    s[1] = v;
    s[2] = a;
    s[3] = z;
    s[4] = q_new;
    s[5] = v_new;
    s[6] = F_sum / n;
    return i;
}

static void outputs(const double *x, const double *extra, double *y)
{
    int axis;
    for (axis = 0; axis < 2; axis++) {
        const double *s = x + axis * NX_AXIS;
        y[XYStage_Y_q_x + axis] = s[4];
        y[XYStage_Y_v_x + axis] = s[5];
        y[XYStage_Y_q_true_x + axis] = s[0];
        y[XYStage_Y_v_true_x + axis] = s[1];
        y[XYStage_Y_F_dis_x + axis] = extra[2 * axis];
        y[XYStage_Y_i_applied_x + axis] = extra[2 * axis + 1];
    }
}

static int init(const double *p, double *x, double *y, char *msg, size_t msglen)
{
    static const double zero[4] = {0.0, 0.0, 0.0, 0.0};
    int axis;
    if (core_check_parameters(&TABLE, p, msg, msglen)) {
        return 1;
    }
    for (axis = 0; axis < 2; axis++) { /* at rest at q0, relaxed bristles */
        double *s = x + axis * NX_AXIS, q0 = p[AX(q0)], res = p[AX(resolution)];
        s[0] = q0;
        s[1] = 0.0;
        s[2] = 0.0;
        s[3] = 0.0;
        s[4] = res == 0.0 ? q0 : core_round(q0 / res) * res;
        s[5] = 0.0;
    }
    outputs(x, zero, y);
    return 0;
}

static int step(const double *p, double *x, const double *u, double *y, double t, double h,
                char *msg, size_t msglen)
{
    double s[2][NX_AXIS + 1], extra[4];
    int axis, k;
    (void)t;
    if (core_check_call(h, XYStage_NU, XYStage_U_NAMES, u, msg, msglen)) {
        return 1;
    }
    for (axis = 0; axis < 2; axis++) {
        double travel = p[AX(travel)];
        for (k = 0; k < NX_AXIS; k++) {
            s[axis][k] = x[axis * NX_AXIS + k];
        }
        extra[2 * axis + 1] = axis_step(p, axis, s[axis], u[XYStage_U_i_x + axis], h);
        extra[2 * axis] = s[axis][NX_AXIS];
        if (!(-travel <= s[axis][0] && s[axis][0] <= travel)) {
            return core_fail(msg, msglen, "q_true.%s = %.4f mm is outside the travel range "
                             "+/-%.4f mm (parameter travel.%s)", axis ? "y" : "x",
                             s[axis][0] * 1e3, travel * 1e3, axis ? "y" : "x");
        }
    }
    for (axis = 0; axis < 2; axis++) {
        for (k = 0; k < NX_AXIS; k++) {
            x[axis * NX_AXIS + k] = s[axis][k];
        }
    }
    outputs(x, extra, y);
    return 0;
}

const BlockInfo XYStage_info = {"XYStage", XYStage_NP, XYStage_NU, XYStage_NY, XYStage_NX, init,
                                step};
