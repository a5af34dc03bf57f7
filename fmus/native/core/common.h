/* What the native blocks share: checks and messages, the libm functions as Python computes
 * them, and the pieces of the contour laws several blocks use (Eqs. 15, 24/25, 28, the
 * sampled PID, the frame held at low speed).  Each function does the operations of the Python
 * it names in the same order (docs/design.md, "The native core"). */
#ifndef CONTOURING_COMMON_H
#define CONTOURING_COMMON_H

/* No contraction of a * b + c into one fused multiply-add (one rounding instead of Python's
   two) whatever flags another build uses (fmpy compile, a target's toolchain; GCC's GNU
   dialects contract by default where the CPU has FMA): the compilers' own spellings of
   -ffp-contract=off, before any function of the including file. */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#elif defined(_MSC_VER)
#pragma fp_contract(off)
#endif

/* Each double operation rounded to double, as Python's: not in the x87's 80-bit registers. */
#include <float.h>
#if defined(FLT_EVAL_METHOD) && FLT_EVAL_METHOD != 0 && FLT_EVAL_METHOD != -1
#error "the native core needs FLT_EVAL_METHOD 0 (on 32-bit x86: -msse2 -mfpmath=sse)"
#endif

#include <stddef.h>

/* the parameter arrays of a block's layout header, for core_check_parameters */
typedef struct CoreParamTable {
    int np;
    const char *const *names;
    const int *kind;
    const double *lo, *hi;
    const int *lo_open;
    const char *const *choices;
} CoreParamTable;

#define CORE_TABLE(B) {B##_NP, B##_P_NAMES, B##_P_KIND, B##_P_MIN, B##_P_MAX, B##_P_MIN_OPEN, \
                       B##_P_CHOICES}

/* a one-line message into msg (msglen bytes with the NUL); returns 1 (a failure status) */
int core_fail(char *msg, size_t msglen, const char *format, ...);
/* Python's repr of a float (shortest text that reads back the same): "0.3", "-1.0", "1e-05" */
void core_repr(double value, char *buf, size_t buflen);

/* every parameter finite, in its range, a whole number, 0/1 or a choice's index as its kind
   says (components.parameters.check_value's messages); 0 ok */
int core_check_parameters(const CoreParamTable *table, const double *p, char *msg, size_t msglen);
/* every input a number: a NaN is refused naming it ("input 'q.x' is NaN"); 0 ok */
int core_check_inputs(int nu, const char *const *names, const double *u, char *msg, size_t msglen);
/* h a positive finite number of seconds (components.parameters.check_step); 0 ok */
int core_check_step(double h, char *msg, size_t msglen);
/* what every step checks first: core_check_step, then core_check_inputs; 0 ok */
int core_check_call(double h, int nu, const char *const *names, const double *u, char *msg,
                    size_t msglen);
/* the init of a block whose state and outputs start at zero: the parameters checked, x and y
   zeroed; 0 ok */
int core_init_zero(const CoreParamTable *table, const double *p, int nx, double *x, int ny,
                   double *y, char *msg, size_t msglen);
/* n doubles copied from `from` to `to` (the outputs a block holds in its state) */
void core_copy(const double *from, double *to, int n);

/* A frame block's step written back: the frame of Eq. 15 (has_frame, n.x, n.y: the state's
   first three elements, CORE_FRAME_FIRST checks it) and the current i_c (i_c.x at x[ic], i_c.y
   after it) into x, then the n_y outputs the state holds from x[held] into y */
void core_frame_keep(double *x, double has_frame, double nx, double ny, int ic, double icx,
                     double icy, int held, double *y, int n_y);
/* The layout core_frame_keep writes checked at compile time (an array of negative size where
   block B's layout header disagrees) */
#define CORE_FRAME_FIRST(B)                                                                     \
    typedef char B##_frame_first[(B##_X_has_frame == 0 && B##_X_n_x == 1 && B##_X_n_y == 2      \
                                  && B##_X_i_c_y == B##_X_i_c_x + 1) ? 1 : -1]

/* Python's math.hypot of two floats (CPython 3.11's vector_norm), not the C library's */
double core_hypot(double x, double y);
/* Python's round(x) of a finite float as a float: half to even, and never -0.0 (round returns
   an int, whose zero has no sign) */
double core_round(double x);
/* Python's float ** for a base >= 0 and a positive finite exponent (float_pow: pow()) */
double core_pow(double base, double exponent);

/* The direction a contour block holds (components.crosscoupled.path_frame,
   components.polar.polar_step): renewed to (a / d, b / d) where fresh, else kept. */
void core_hold_direction(int fresh, double a, double b, double d, double *ux, double *uy);
/* Eq. 15's frame from the reference velocity: speed = |v| (Eq. 7), renewed at a speed of at
   least v_min (fresh), else held; *has_frame |= fresh.  Returns fresh. */
int core_path_frame(double v_min, double vx, double vy, double *has_frame, double *nx, double *ny,
                    double *speed);
/* Eqs. 15, 19, 20, 24 and 25 from the inputs (x, y pairs): the frame renewed or held
   (core_path_frame) and the errors in it, e = {e_n, e_t, de_n, de_t}; returns fresh. */
int core_frame_step(double v_min, const double *q_ref, const double *v_ref, const double *q,
                    const double *v, double *has_frame, double *nx, double *ny, double *speed,
                    double e[4]);
/* Eq. 24 (and 25): (e_n, e_t) = J (e_x, e_y), J = [[nx, ny], [-ny, nx]] */
void core_frame_errors(double nx, double ny, double ex, double ey, double *en, double *et);
/* Eq. 28: (i_x, i_y) = J^T (i_n, i_t) */
void core_frame_back(double nx, double ny, double in, double it, double *ix, double *iy);
/* the sampled PID of the contour blocks (components.crosscoupled.pid_step): the sum
   I + h e (backward Euler) into *summed, returns Kp e + Ki sum + Kd rate */
double core_pid(double Kp, double Ki, double Kd, double integral, double e, double rate, double h,
                double *summed);

#endif
