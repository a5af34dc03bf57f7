/* The repetitive controller of the RepetitiveControl FMU in C: components/learning.py, bit for
 * bit (the same operations in the same order, no contraction: common.h's pragma).
 *
 * With the lap period N samples (fractional: N = lap_period / h, h the table's period, or
 * the table's length when lap_period is 0), the error e_n = q_n - q_ref_n against the table's
 * own row n, the gain g, the lead p and the binomial FIR of 2m + 1 taps (the module
 * docstring's equation)
 *
 *     c_n = sum_{j=-m..m} w_j [ c(n - N + j) - g e(n - N + j + p) ],   w_j = comb(2m, m+j) 4^-m,
 *
 * where c(x), e(x) at a fractional index x interpolate linearly between the two neighbouring
 * samples (RepetitiveControl._at; 0 before the start and past what is known).  The outputs of
 * sample n: q_ref_n + c_n, v_ref_k + (c_{k+1} - c_{k-1}) / (2 h) at k = n + v_ahead and
 * a_ref_k + (c_{k+1} - 2 c_k + c_{k-1}) / h^2 at k = n + a_ahead, the rows clamped to the
 * table (RepetitiveControl._row).  Python computes c_k once, the first time an output asks
 * for it, from the memory it has then; so here: after step n every c up to n + A + 1
 * (A = max(v_ahead, a_ahead)) is known, one more each step, each from the errors recorded
 * so far.
 *
 * The lap memory.  Python keeps every sample's e and c; a step reads only the recent ones.
 * When step n computes c_k (k = n + A + 1, the only new one) it reads c and e at indices
 * from floor(k - N - m) >= k - ceil(N) - m up to k - N + m + p + 1, and the outputs read c
 * from n - 1 = k - A - 2 up to k.  So each signal keeps the last
 *
 *     R >= max(ceil(N) + m, A + 2) + 1
 *
 * samples in a ring (sample i at i mod R; R the power of two at or above that bound, so the
 * index is a mask): nothing older is ever read, and a run of any length uses the same R.
 * R is refused beyond MAX_MEMORY (4 rings of R doubles: 128 MiB, a lap of 7 minutes at
 * 10 kHz), a bound Python has not (its lists grow with the run).
 */
#include "repetitive.h"

#include "RepetitiveControl_layout.h"
#include "table.h"

#include "common.h" /* FMA contraction off and doubles rounded as Python's, in any build */

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NAXES 2
#define MAX_TAPS 511 /* 4.0 ** m is a finite double for m <= 511 (Python: OverflowError) */
#define MAX_MEMORY 4194304.0 /* samples per ring: components.learning.MAX_RING */

/* What a step changes: the step counter (errors recorded), the corrections computed, the
   rings e[axis] then c[axis], R doubles each. */
typedef struct Memory {
    long long n;  /* steps taken: e_0 .. e_{n-1} recorded */
    long long nc; /* c_0 .. c_{nc-1} computed */
    double rings[1]; /* e_x, e_y, c_x, c_y: NAXES * 2 * R */
} Memory;

typedef struct Repetitive {
    Table table;       /* the columns as read: no look-ahead applied (rows read at k + ahead) */
    double lap;        /* N, samples */
    double gain;
    double two_h;      /* 2 * h */
    double h_squared;  /* h ** 2: libm's pow, as Python's float ** int */
    long long m, lead, v_ahead, a_ahead, ahead; /* ahead: max(v_ahead, a_ahead) */
    long long ring;    /* R, a power of two */
    double *w;         /* the 2m + 1 weights */
    double first[6];   /* the outputs before the first step */
    size_t memory_size;
    Memory *mem;
} Repetitive;

/* ---- the binomial weights -------------------------------------------------------------- */

/* A natural number as little-endian 32-bit limbs. */
static void mul_small(uint32_t *limb, int n, uint32_t v) {
    uint64_t carry = 0;
    int i;
    for (i = 0; i < n; i++) {
        uint64_t t = (uint64_t)limb[i] * v + carry;
        limb[i] = (uint32_t)t;
        carry = t >> 32;
    }
}

static void div_small(uint32_t *limb, int n, uint32_t v) { /* exact division here */
    uint64_t rem = 0;
    int i;
    for (i = n - 1; i >= 0; i--) {
        uint64_t t = (rem << 32) | limb[i];
        limb[i] = (uint32_t)(t / v);
        rem = t % v;
    }
}

static int bit(const uint32_t *limb, long i) { return (int)((limb[i / 32] >> (i % 32)) & 1u); }

/* The number as the nearest double, ties to even: Python's float(int). */
static double to_double(const uint32_t *limb, int n) {
    long bits = 0, i;
    int top = n - 1;
    uint64_t mantissa = 0;
    int round, sticky = 0;
    while (top >= 0 && limb[top] == 0) top--;
    if (top < 0) return 0.0;
    bits = 32L * top;
    for (i = 31; i >= 0; i--)
        if ((limb[top] >> i) & 1u) {
            bits += i + 1;
            break;
        }
    if (bits <= 53) { /* exact */
        for (i = bits - 1; i >= 0; i--) mantissa = (mantissa << 1) | (uint64_t)bit(limb, i);
        return (double)mantissa;
    }
    for (i = bits - 1; i >= bits - 53; i--) mantissa = (mantissa << 1) | (uint64_t)bit(limb, i);
    round = bit(limb, bits - 54);
    for (i = bits - 55; i >= 0 && !sticky; i--) sticky = bit(limb, i);
    if (round && (sticky || (mantissa & 1u))) mantissa++; /* 2^53 at most: still exact */
    return ldexp((double)mantissa, (int)(bits - 53));
}

int repetitive_binomial(int m, double *w) {
    /* comb(2m, k) exactly, k = 0 .. 2m: comb(2m, k + 1) = comb(2m, k) (2m - k) / (k + 1) */
    int n = 2 * m, limbs = (2 * m + 11) / 32 + 2, k;
    double scale;
    uint32_t *comb;
    if (m < 0 || m > MAX_TAPS) return 0;
    comb = calloc((size_t)limbs, sizeof *comb);
    if (comb == NULL) return 0;
    comb[0] = 1;
    scale = ldexp(1.0, 2 * m); /* 4.0 ** m, exact */
    for (k = 0; k <= n; k++) {
        w[k] = to_double(comb, limbs) / scale; /* exact: a power of two, no underflow */
        mul_small(comb, limbs, (uint32_t)(n - k));
        div_small(comb, limbs, (uint32_t)(k + 1));
    }
    free(comb);
    return 1;
}

/* ---- the law ----------------------------------------------------------------------------- */

static double *ring_of(const Repetitive *rc, int which, int axis) { /* which: 0 e, 1 c */
    return rc->mem->rings + (size_t)(which * NAXES + axis) * (size_t)rc->ring;
}

/* RepetitiveControl._row: row k of column `col` (TABLE_Q + output index), clamped. */
static double row(const Repetitive *rc, int col, long long k) {
    long long last = rc->table.rows - 1;
    return rc->table.columns[col][k < 0 ? 0 : (k > last ? last : k)];
}

/* A fractional index x of RepetitiveControl._at: its whole part and fraction (x - floor(x)). */
typedef struct Tap {
    long long i;
    double f;
} Tap;

static Tap tap(double x) {
    /* floor(x) without the C library's call (it is one at -O2 without SSE4.1): truncated
       toward zero, one less for a negative non-integer (exact for |x| < 2^63; x is a sample
       index here, far below) */
    double whole = (double)(long long)x;
    Tap t;
    if (whole > x) whole -= 1.0;
    t.i = (long long)whole;
    t.f = x - whole;
    return t;
}

/* RepetitiveControl._at: the `count` samples known of a ring at the fractional index t (0
   before the start and past the end; `inside`: t and t + 1 known to be within them). */
static double at(const double *ring, long long count, long long mask, Tap t, int inside) {
    double lo = inside || (0 <= t.i && t.i < count) ? ring[t.i & mask] : 0.0;
    double hi = inside || (0 <= t.i + 1 && t.i + 1 < count) ? ring[(t.i + 1) & mask] : 0.0;
    return t.f == 0.0 ? lo : lo + t.f * (hi - lo);
}

/* Every c_k up to k = last, in order, from the errors recorded so far
   (RepetitiveControl._correction's loop; the sum from 0.0, left to right, as Python's).  The
   two axes' sums go side by side (each its own operations in its order: its bits), the
   fractional indices of a tap, the same for both, taken once. */
static void corrections(Repetitive *rc, long long last) {
    Memory *mem = rc->mem;
    const long long mask = rc->ring - 1;
    const double *e[NAXES];
    double *c[NAXES];
    int axis, j;
    for (axis = 0; axis < NAXES; axis++) {
        e[axis] = ring_of(rc, 0, axis);
        c[axis] = ring_of(rc, 1, axis);
    }
    for (; mem->nc <= last; mem->nc++) {
        long long k = mem->nc;
        double base = ((double)k - rc->lap) - (double)rc->m, sum[NAXES] = {0.0, 0.0};
        Tap first = tap(base), end = tap(base + (double)(2 * rc->m + rc->lead));
        /* every tap within the samples known (most steps): at() needs no tests (one sample
           of margin at the end: a tap's x + lead may round across an integer that
           base + 2m + lead does not) */
        int inside = first.i >= 0 && end.i + 2 < k && end.i + 2 < mem->n;
        for (j = 0; j <= 2 * rc->m; j++) {
            double x = base + (double)j;
            Tap tc = tap(x), te = tap(x + (double)rc->lead);
            for (axis = 0; axis < NAXES; axis++) {
                sum[axis] += rc->w[j] * (at(c[axis], k, mask, tc, inside) -
                                         rc->gain * at(e[axis], mem->n, mask, te, inside));
            }
        }
        for (axis = 0; axis < NAXES; axis++) {
            c[axis][k & mask] = sum[axis];
        }
    }
}

static double correction(const Repetitive *rc, int axis, long long k) {
    return k >= 0 ? ring_of(rc, 1, axis)[k & (rc->ring - 1)] : 0.0;
}

/* RepetitiveControl._outputs(n): SIGNALS' order, each signal's axes x, y. */
static void outputs(Repetitive *rc, long long n, double *y) {
    int axis;
    corrections(rc, n + rc->ahead + 1);
    for (axis = 0; axis < NAXES; axis++) {
        long long v = n + rc->v_ahead, a = n + rc->a_ahead;
        y[axis] = row(rc, TABLE_Q + axis, n) + correction(rc, axis, n);
        y[2 + axis] = row(rc, TABLE_Q + 2 + axis, v) +
                      (correction(rc, axis, v + 1) - correction(rc, axis, v - 1)) / rc->two_h;
        y[4 + axis] = row(rc, TABLE_Q + 4 + axis, a) +
                      (correction(rc, axis, a + 1) - 2.0 * correction(rc, axis, a) +
                       correction(rc, axis, a - 1)) / rc->h_squared;
    }
}

void repetitive_step(void *data, const double *u, double h, double *y) {
    Repetitive *rc = data;
    long long n = rc->mem->n;
    int axis;
    (void)h; /* step_values' h: the derivatives use the table's period, as Python's */
    for (axis = 0; axis < NAXES; axis++)
        ring_of(rc, 0, axis)[n & (rc->ring - 1)] = u[axis] - row(rc, TABLE_Q + axis, n);
    rc->mem->n = n + 1; /* e_n known to the corrections computed now */
    outputs(rc, n, y);
}

/* ---- load, the FMU state ---------------------------------------------------------------- */

void repetitive_unload(void *data) {
    Repetitive *rc = data;
    if (rc == NULL) return;
    table_free(&rc->table);
    free(rc->w);
    free(rc->mem);
    free(rc);
}

/* RepetitiveControl.__init__'s checks and lap, in its order, on the table at `path` or, with
   path NULL, the `rows` rows of `columns` handed over; 0 with Python's message. */
static int setup(Repetitive *rc, const char *path, long rows, const double *const *columns,
                 const double *p, char *msg, size_t n) {
    char text[40];
    double need, ring;
    rc->gain = p[RepetitiveControl_P_gain];
    if (!(0.0 < rc->gain && rc->gain <= 2.0)) { /* RepetitiveParams.__post_init__ */
        core_repr(rc->gain, text, sizeof text); /* Python's repr, as the message's */
        snprintf(msg, n, "parameter 'gain' must be in (0, 2], got %s", text);
        return 0;
    }
    if (path != NULL ? !table_read(path, &rc->table, msg, n)
                     : !table_copy(rows, columns, &rc->table, msg, n)) {
        return 0;
    }
    rc->m = (long long)p[RepetitiveControl_P_taps];
    rc->lead = (long long)p[RepetitiveControl_P_lead];
    rc->v_ahead = (long long)p[RepetitiveControl_P_v_ahead];
    rc->a_ahead = (long long)p[RepetitiveControl_P_a_ahead];
    rc->ahead = rc->v_ahead > rc->a_ahead ? rc->v_ahead : rc->a_ahead;
    rc->two_h = 2.0 * rc->table.period;
    {
        volatile double two = 2.0; /* pow itself (not folded into h * h): Python's h ** 2 */
        rc->h_squared = pow(rc->table.period, two);
    }
    rc->lap = p[RepetitiveControl_P_lap_period] > 0.0
                  ? p[RepetitiveControl_P_lap_period] / rc->table.period
                  : (double)rc->table.rows;
    need = (double)rc->m + (double)rc->lead + (double)rc->a_ahead + 3.0; /* exact integers */
    if (rc->lap < need) {
        snprintf(msg, n, "parameter 'lap_period' must be at least %.0f samples (the FIR, the "
                 "lead and the look-ahead within one lap), got %.6g samples", need, rc->lap);
        return 0;
    }
    if (rc->m > MAX_TAPS) {
        snprintf(msg, n, "parameter 'taps' must be at most %d (4.0 ** taps a finite double), "
                 "got %lld", MAX_TAPS, rc->m);
        return 0;
    }
    need = fmax(ceil(rc->lap) + (double)rc->m, (double)rc->ahead + 2.0) + 1.0;
    for (ring = 1.0; ring < need && ring <= MAX_MEMORY; ring *= 2.0) continue; /* R */
    if (ring > MAX_MEMORY) {
        snprintf(msg, n, "parameter 'lap_period' with taps and look-ahead needs a lap memory of "
                 "%.0f samples, more than the %.0f a ring holds (a lap of %.6g s)", need,
                 MAX_MEMORY, MAX_MEMORY * rc->table.period); /* components.learning's words */
        return 0;
    }
    rc->ring = (long long)ring;
    return 1;
}

static void *load(const char *path, long rows, const double *const *columns, const double *p,
                  char *msg, size_t n) {
    Repetitive *rc = calloc(1, sizeof *rc);
    if (rc == NULL) {
        snprintf(msg, n, "out of memory");
        return NULL;
    }
    if (!setup(rc, path, rows, columns, p, msg, n)) {
        repetitive_unload(rc);
        return NULL;
    }
    rc->w = malloc((size_t)(2 * rc->m + 1) * sizeof(double));
    rc->memory_size = offsetof(Memory, rings) +
                      (size_t)(2 * NAXES) * (size_t)rc->ring * sizeof(double);
    rc->mem = calloc(1, rc->memory_size);
    if (rc->w == NULL || rc->mem == NULL || !repetitive_binomial((int)rc->m, rc->w)) {
        snprintf(msg, n, "the lap memory of %lld samples does not fit in memory", rc->ring);
        repetitive_unload(rc);
        return NULL;
    }
    outputs(rc, 0, rc->first); /* RepetitiveControl.reset: _outputs(0), no error recorded */
    return rc;
}

void *repetitive_load(const char *path, const double *p, char *msg, size_t n) {
    return load(path, 0, NULL, p, msg, n);
}

void *repetitive_load_columns(long rows, const double *const *columns, const double *p,
                              char *msg, size_t n) {
    return load(NULL, rows, columns, p, msg, n);
}

void repetitive_outputs(const void *data, double *y) {
    memcpy(y, ((const Repetitive *)data)->first, sizeof ((const Repetitive *)data)->first);
}

size_t repetitive_memory_size(const void *data) { return ((const Repetitive *)data)->memory_size; }

void repetitive_save(const void *data, void *into) {
    const Repetitive *rc = data;
    memcpy(into, rc->mem, rc->memory_size);
}

void repetitive_restore(void *data, const void *from) {
    Repetitive *rc = data;
    memcpy(rc->mem, from, rc->memory_size);
}
