/* What the native blocks share (common.h): checks and messages, Python's hypot, round and
 * float power, and the pieces of the contour laws several blocks use. */
#include "common.h"

#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "layout_kinds.h"

int core_fail(char *msg, size_t msglen, const char *format, ...)
{
    va_list args;
    if (msg != NULL && msglen > 0) {
        va_start(args, format);
        vsnprintf(msg, msglen, format, args);
        va_end(args);
    }
    return 1;
}

/* Python's repr: the shortest digits that read back the same; fixed notation for decimal
   exponents -4 <= e < 16, else d.ddde+XX; ".0" on a whole number. */
void core_repr(double value, char *buf, size_t buflen)
{
    char digits[40], mant[24];
    int precision, exponent, n, k, pos = 0;
    char *e;
    if (buflen == 0) {
        return;
    }
    if (isnan(value)) {
        snprintf(buf, buflen, "nan");
        return;
    }
    if (isinf(value)) {
        snprintf(buf, buflen, value > 0 ? "inf" : "-inf");
        return;
    }
    for (precision = 1; precision <= 17; precision++) {
        snprintf(digits, sizeof digits, "%.*e", precision - 1, value);
        if (strtod(digits, NULL) == value) {
            break;
        }
    }
    /* digits is [-]d[.ddd]e[+-]XX: the significant digits and the decimal exponent */
    e = strchr(digits, 'e');
    exponent = atoi(e + 1);
    *e = '\0';
    for (k = 0, n = 0; digits[k] != '\0' && n < (int)sizeof mant - 1; k++) {
        if (digits[k] >= '0' && digits[k] <= '9') {
            mant[n++] = digits[k];
        }
    }
    mant[n] = '\0';
    if (exponent < -4 || exponent >= 16) {
        snprintf(buf, buflen, "%s%c%s%se%c%02d", value < 0 ? "-" : "", mant[0], n > 1 ? "." : "",
                 mant + 1, exponent < 0 ? '-' : '+', abs(exponent));
        return;
    }
    {
        char out[48];
        if (value < 0 || (value == 0.0 && signbit(value))) {
            out[pos++] = '-';
        }
        if (exponent < 0) {
            out[pos++] = '0';
            out[pos++] = '.';
            for (k = -1; k > exponent; k--) {
                out[pos++] = '0';
            }
            for (k = 0; k < n; k++) {
                out[pos++] = mant[k];
            }
        } else {
            for (k = 0; k <= exponent; k++) {
                out[pos++] = k < n ? mant[k] : '0';
            }
            out[pos++] = '.';
            if (n > exponent + 1) {
                for (k = exponent + 1; k < n; k++) {
                    out[pos++] = mant[k];
                }
            } else {
                out[pos++] = '0';
            }
        }
        out[pos] = '\0';
        snprintf(buf, buflen, "%s", out);
    }
}

int core_check_parameters(const CoreParamTable *t, const double *p, char *msg, size_t msglen)
{
    int i;
    char got[40], bound[40];
    for (i = 0; i < t->np; i++) {
        double v = p[i];
        const char *name = t->names[i];
        core_repr(v, got, sizeof got);
        switch (t->kind[i]) {
        case CORE_KIND_BOOLEAN:
            if (!(v == 0.0 || v == 1.0)) {
                return core_fail(msg, msglen, "parameter '%s' must be 0 (false) or 1 (true), got %s",
                                 name, got);
            }
            continue;
        case CORE_KIND_CHOICE:
            if (!(v >= t->lo[i] && v <= t->hi[i] && v == floor(v))) {
                return core_fail(msg, msglen, "parameter '%s' must be the index (0 to %d) of one of "
                                 "%s, got %s", name, (int)t->hi[i], t->choices[i], got);
            }
            continue;
        case CORE_KIND_INTEGER:
            if (!(isfinite(v) && v == floor(v) && fabs(v) <= 2147483647.0)) {
                return core_fail(msg, msglen, "parameter '%s' must be a whole number, got %s", name,
                                 got);
            }
            break;
        default:
            if (!isfinite(v)) {
                return core_fail(msg, msglen, "parameter '%s' must be a finite number, got %s", name,
                                 got);
            }
        }
        if (t->lo_open[i] ? !(v > t->lo[i]) : !(v >= t->lo[i])) {
            if (t->kind[i] == CORE_KIND_INTEGER) {  /* a positive integer: >= 1, said > 0 */
                return core_fail(msg, msglen, "parameter '%s' must be > %d, got %d", name,
                                 (int)t->lo[i] - 1, (int)v);
            }
            core_repr(t->lo[i], bound, sizeof bound);
            if (t->lo[i] == 0.0) {
                snprintf(bound, sizeof bound, "0");
            }
            return core_fail(msg, msglen, "parameter '%s' must be %s %s, got %s", name,
                             t->lo_open[i] ? ">" : ">=", bound, got);
        }
        if (!(v <= t->hi[i])) {
            core_repr(t->hi[i], bound, sizeof bound);
            return core_fail(msg, msglen, "parameter '%s' must be <= %s, got %s", name, bound, got);
        }
    }
    return 0;
}

int core_check_inputs(int nu, const char *const *names, const double *u, char *msg, size_t msglen)
{
    int i;
    for (i = 0; i < nu; i++) {
        if (isnan(u[i])) {
            return core_fail(msg, msglen, "input '%s' is NaN", names[i]);
        }
    }
    return 0;
}

int core_check_step(double h, char *msg, size_t msglen)
{
    char got[40];
    if (isfinite(h) && h > 0.0) {
        return 0;
    }
    core_repr(h, got, sizeof got);
    return core_fail(msg, msglen, "step size 'h' must be a positive finite number of seconds, got %s",
                     got);
}

int core_check_call(double h, int nu, const char *const *names, const double *u, char *msg,
                    size_t msglen)
{
    return core_check_step(h, msg, msglen) || core_check_inputs(nu, names, u, msg, msglen);
}

int core_init_zero(const CoreParamTable *table, const double *p, int nx, double *x, int ny,
                   double *y, char *msg, size_t msglen)
{
    int k;
    if (core_check_parameters(table, p, msg, msglen)) {
        return 1;
    }
    for (k = 0; k < nx; k++) {
        x[k] = 0.0;
    }
    for (k = 0; k < ny; k++) {
        y[k] = 0.0;
    }
    return 0;
}

void core_copy(const double *from, double *to, int n)
{
    int k;
    for (k = 0; k < n; k++) {
        to[k] = from[k];
    }
}

void core_frame_keep(double *x, double has_frame, double nx, double ny, int ic, double icx,
                     double icy, int held, double *y, int n_y)
{
    x[0] = has_frame;
    x[1] = nx;
    x[2] = ny;
    x[ic] = icx;
    x[ic + 1] = icy;
    core_copy(x + held, y, n_y);
}

/* CPython 3.11's math.hypot for two arguments (Modules/mathmodule.c, vector_norm): the
   squares summed in extended precision (Veltkamp-Dekker splitting, compensated sums started
   from 1.0), a square root and one differential correction; below the normal range the
   plain scaled form.  Correctly rounded in all but rare cases, which is what makes it
   differ from the C library's hypot (glibc: in about 0.5 % of random arguments, measured):
   so the core computes what Python computes, operation for operation. */
double core_hypot(double x, double y)
{
    const double T27 = 134217729.0; /* 2**27 + 1 */
    double v[2], max, scale, csum = 1.0, old, frac1 = 0.0, frac2 = 0.0, frac3 = 0.0;
    double a, t, hi, lo, h;
    int i, max_e;
    v[0] = fabs(x);
    v[1] = fabs(y);
    max = v[0] < v[1] ? v[1] : v[0];
    if (isinf(v[0]) || isinf(v[1])) {
        return INFINITY;
    }
    if (isnan(x) || isnan(y)) {
        return NAN;
    }
    if (max == 0.0) {
        return max;
    }
    frexp(max, &max_e);
    if (max_e < -1023) { /* subnormal: 1/max would overflow the scale */
        for (i = 0; i < 2; i++) {
            a = v[i] / max;
            a = a * a;
            old = csum;
            csum += a;
            frac1 += (old - csum) + a;
        }
        return max * sqrt(csum - 1.0 + frac1);
    }
    scale = ldexp(1.0, -max_e);
    for (i = 0; i < 2; i++) {
        a = v[i] * scale;
        t = a * T27;
        hi = t - (t - a);
        lo = a - hi;
        a = hi * hi;
        old = csum;
        csum += a;
        frac1 += (old - csum) + a;
        a = 2.0 * hi * lo;
        old = csum;
        csum += a;
        frac2 += (old - csum) + a;
        frac3 += lo * lo;
    }
    h = sqrt(csum - 1.0 + (frac1 + frac2 + frac3));
    t = h * T27;
    hi = t - (t - h);
    lo = h - hi;
    a = -hi * hi;
    old = csum;
    csum += a;
    frac1 += (old - csum) + a;
    a = -2.0 * hi * lo;
    old = csum;
    csum += a;
    frac2 += (old - csum) + a;
    a = -lo * lo;
    old = csum;
    csum += a;
    frac3 += (old - csum) + a;
    a = csum - 1.0 + (frac1 + frac2 + frac3);
    return (h + a / (2.0 * h)) / scale;
}

double core_round(double x)
{
    double r = rint(x); /* the default rounding mode: to nearest, ties to even */
    return r == 0.0 ? 0.0 : r;
}

/* float_pow (Objects/floatobject.c) for base >= 0, exponent > 0 finite: 0 ** e is 0.0,
   1 ** e is 1.0, NaN stays NaN, otherwise the C library's pow -- the one Python calls. */
double core_pow(double base, double exponent)
{
    if (base == 0.0) {
        return 0.0;
    }
    if (base == 1.0) {
        return 1.0;
    }
    return pow(base, exponent);
}

void core_hold_direction(int fresh, double a, double b, double d, double *ux, double *uy)
{
    if (fresh) {
        *ux = a / d;
        *uy = b / d;
    }
}

int core_path_frame(double v_min, double vx, double vy, double *has_frame, double *nx, double *ny,
                    double *speed)
{
    int fresh;
    *speed = core_hypot(vx, vy);                         /* Eq. 7 */
    fresh = *speed >= v_min;
    core_hold_direction(fresh, vy, -vx, *speed, nx, ny); /* Eq. 15 */
    if (fresh) {
        *has_frame = 1.0;
    }
    return fresh;
}

int core_frame_step(double v_min, const double *q_ref, const double *v_ref, const double *q,
                    const double *v, double *has_frame, double *nx, double *ny, double *speed,
                    double e[4])
{
    int fresh = core_path_frame(v_min, v_ref[0], v_ref[1], has_frame, nx, ny, speed); /* Eq. 15 */
    double ex = q[0] - q_ref[0];                                                        /* Eq. 19 */
    double ey = q[1] - q_ref[1];
    double evx = v[0] - v_ref[0];                                                       /* Eq. 20 */
    double evy = v[1] - v_ref[1];
    core_frame_errors(*nx, *ny, ex, ey, &e[0], &e[1]);   /* Eq. 24 */
    core_frame_errors(*nx, *ny, evx, evy, &e[2], &e[3]); /* Eq. 25 */
    return fresh;
}

void core_frame_errors(double nx, double ny, double ex, double ey, double *en, double *et)
{
    *en = nx * ex + ny * ey;
    *et = -ny * ex + nx * ey;
}

void core_frame_back(double nx, double ny, double in, double it, double *ix, double *iy)
{
    *ix = nx * in - ny * it;
    *iy = ny * in + nx * it;
}

double core_pid(double Kp, double Ki, double Kd, double integral, double e, double rate, double h,
                double *summed)
{
    *summed = integral + h * e;
    return Kp * e + Ki * *summed + Kd * rate;
}
