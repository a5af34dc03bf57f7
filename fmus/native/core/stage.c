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

/* The constants of one axis for one step (components.stage.AxisConstants). */
typedef struct Axis {
    double Kt, inv_m, i_max, Fc, dF, inv_vs2, s0, s1, s2, ripple, pitch, phase, F_bias;
    double resolution, dt;
    int friction, n;
} Axis;

static void axis_constants(const double *p, int axis, double h, Axis *A)
{
    const double vs = p[AX(vs)];
    A->Kt = p[AX(Kt)];
    A->inv_m = 1.0 / p[AX(M)];
    A->i_max = p[AX(i_max)];
    A->friction = p[AX(friction)] != 0.0;
    A->Fc = p[AX(Fc)];
    A->dF = p[AX(Fs)] - p[AX(Fc)];
    A->inv_vs2 = 1.0 / (vs * vs);
    A->s0 = p[AX(sigma0)];
    A->s1 = p[AX(sigma1)];
    A->s2 = p[AX(sigma2)];
    A->ripple = p[AX(ripple_amplitude)];
    A->pitch = p[AX(ripple_pitch)];
    A->phase = p[AX(ripple_phase)];
    A->F_bias = p[AX(F_bias)];
    A->resolution = p[AX(resolution)];
    A->n = A->friction || A->ripple > 0.0 || A->F_bias != 0.0 ? (int)p[XYStage_P_n_substeps] : 1;
    A->dt = h / A->n;
}

/* One constant-force sub-step of one axis (components.stage.axis_step's loop body): s =
   {q, v, a, z} advanced in place, the disturbance added to *F_sum. */
static void substep(const Axis *A, double force, double *s, double *F_sum)
{
    const double dt = A->dt;
    double q = s[0], v = s[1], a = s[2];
    /* the disturbance at the predicted mid-sub-step state (F_l = 0 with none) */
    double F_l = A->F_bias, a_new;
    if (A->friction) {
        double z_new, F_f = lugre_advance(s[3], v + 0.5 * a * dt, dt, A->Fc, A->dF, A->inv_vs2,
                                          A->s0, A->s1, A->s2, &z_new);
        F_l = F_l + F_f;
        s[3] = z_new;
    }
    if (A->ripple > 0.0) {
        F_l = F_l + A->ripple * sin(TWO_PI * (q + 0.5 * v * dt) / A->pitch + A->phase);
    }
    a_new = (force - F_l) * A->inv_m;
    *F_sum = *F_sum + F_l;
    s[0] = q + (v + 0.5 * a_new * dt) * dt;
    s[1] = v + a_new * dt;
    s[2] = a_new;
}

/* One sample of both axes (components.stage.axis_step with floats, once per axis): s[axis] =
   {q, v, a, z, q_meas, v_meas} advanced in place, s[axis][6] the mean disturbance, i[axis]
   the current applied.  The two axes' sub-steps alternate: each axis' operations are its own,
   in its order (so its bits), but the two independent chains overlap in the CPU. */
static void axes_step(const double *p, double s[2][NX_AXIS + 1], double i[2], double h)
{
    Axis A[2];
    double force[2], F_sum[2] = {0.0, 0.0};
    const int ideal = p[XYStage_P_velocity_mode] == XYStage_E_velocity_mode_ideal;
    const double alpha = ideal ? 0.0 : 1.0 - exp(-(TWO_PI * p[XYStage_P_velocity_cutoff]) * h);
    int axis, j, n;
    for (axis = 0; axis < 2; axis++) {
        axis_constants(p, axis, h, &A[axis]);
        if (i[axis] > A[axis].i_max || i[axis] < -A[axis].i_max) { /* the amplifier's limit */
            i[axis] = i[axis] > A[axis].i_max ? A[axis].i_max : -A[axis].i_max;
        }
        force[axis] = A[axis].Kt * i[axis];
    }
    n = A[0].n > A[1].n ? A[0].n : A[1].n;
    for (j = 0; j < n; j++) {
        for (axis = 0; axis < 2; axis++) {
            if (j < A[axis].n) {
                substep(&A[axis], force[axis], s[axis], &F_sum[axis]);
            }
        }
    }
    for (axis = 0; axis < 2; axis++) {
        double *x = s[axis], q = x[0], res = A[axis].resolution;
        double q_new = res != 0.0 ? core_round(q / res) * res : q; /* the encoder */
        x[5] = ideal ? x[1] : x[5] + alpha * ((q_new - x[4]) / h - x[5]);
        x[4] = q_new;
        x[6] = F_sum[axis] / A[axis].n;
    }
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
    double s[2][NX_AXIS + 1], extra[4], i[2];
    int axis, k;
    (void)t;
    if (core_check_call(h, XYStage_NU, XYStage_U_NAMES, u, msg, msglen)) {
        return 1;
    }
    for (axis = 0; axis < 2; axis++) {
        for (k = 0; k < NX_AXIS; k++) {
            s[axis][k] = x[axis * NX_AXIS + k];
        }
        i[axis] = u[XYStage_U_i_x + axis];
    }
    axes_step(p, s, i, h);
    for (axis = 0; axis < 2; axis++) {
        double travel = p[AX(travel)];
        extra[2 * axis + 1] = i[axis];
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

CORE_BLOCK_INFO(XYStage);
