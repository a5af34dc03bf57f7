/* The cross-coupled law both cross-coupled blocks run (crosscoupled.c, variablegain.c). */
#ifndef CONTOURING_CROSSCOUPLED_H
#define CONTOURING_CROSSCOUPLED_H

/* The state a cross-coupled step reads and writes (the first elements of both blocks' x, in
   their state tables' order: has_frame, n.x, n.y, integral, i_c.x, i_c.y, eps). */
typedef struct CrossCoupledState {
    double has_frame, nx, ny, integral, i_cx, i_cy, eps;
} CrossCoupledState;

/* components.crosscoupled.cross_coupled_step: one sample with the signed curvature kappa
   (0: Koren's CCC); gains = {Kp, Ki, Kd, enabled, v_min}; q_ref, v_ref, q, v as x, y pairs.
   Writes *s; *speed and *rate for the NaN checks. */
void core_cross_coupled_step(const double *gains, double h, double kappa, const double *q_ref,
                             const double *v_ref, const double *q, const double *v,
                             CrossCoupledState *s, double *speed, double *rate);
/* the NaN checks of CrossCoupledContour._store (what names the inputs: nan_inputs); 0 ok */
int core_cross_coupled_check(const CrossCoupledState *s, double speed, double rate,
                             const char *nan_inputs, char *msg, size_t msglen);

/* The order core_cross_coupled_step reads (gains) and writes (state) checked at compile time:
   an array of negative size where a layout header disagrees. */
#define CORE_CROSS_COUPLED_LAYOUT(B)                                                            \
    typedef char B##_gains_in_order[(B##_P_Kp == 0 && B##_P_Ki == 1 && B##_P_Kd == 2             \
                                     && B##_P_enabled == 3 && B##_P_v_min == 4) ? 1 : -1];      \
    typedef char B##_state_in_order[(B##_X_has_frame == 0 && B##_X_n_x == 1 && B##_X_n_y == 2   \
                                     && B##_X_integral == 3 && B##_X_i_c_x == 4                 \
                                     && B##_X_i_c_y == 5 && B##_X_eps == 6                      \
                                     && sizeof(CrossCoupledState) == 7 * sizeof(double)) ? 1 : -1]

#endif
