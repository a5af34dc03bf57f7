/* The batch's running metrics (metrics.h): PathDistance's true contour error and
 * BatchMetrics.flush's accumulation, each operation the numpy code's, in its order.
 *
 * The nearest vertex: numpy asks scipy's cKDTree, which returns the vertex of least squared
 * distance (its sum (0 + dx * dx) + dy * dy, a third coordinate adding + 0 for several paths:
 * the same value); here a k-d tree of each path does the same search, exactly (a subtree is
 * skipped only when its bound exceeds the best so far, so every vertex as near as the best is
 * seen).  Only where two vertices share the least distance does the choice depend on the
 * tree; such points are handed back (ties) for the caller to ask scipy. */
#include <math.h>

#include "common.h"
#include "metrics.h"

/* a tree node of at most LEAF vertices is searched through */
#define LEAF 16

/* Wirth's selection: perm[lo .. hi) reordered so that perm[k] has the k-th coordinate c, those
   before it none greater, those after it none smaller. */
static void select_kth(long *perm, long lo, long hi, long k, const double *c)
{
    long l = lo, r = hi - 1;
    while (l < r) {
        const double pivot = c[perm[k]];
        long i = l, j = r;
        do {
            while (c[perm[i]] < pivot) {
                i++;
            }
            while (pivot < c[perm[j]]) {
                j--;
            }
            if (i <= j) {
                const long swap = perm[i];
                perm[i] = perm[j];
                perm[j] = swap;
                i++;
                j--;
            }
        } while (i <= j);
        if (j < k) {
            l = i;
        }
        if (k < i) {
            r = j;
        }
    }
}

/* the node perm[lo .. hi): its median along its wider coordinate at the middle, split there */
static void build(const CorePath *P, long lo, long hi)
{
    double x0, x1, y0, y1;
    long i, mid;
    int d;
    if (hi - lo <= LEAF) {
        return;
    }
    x0 = x1 = P->px[P->perm[lo]];
    y0 = y1 = P->py[P->perm[lo]];
    for (i = lo + 1; i < hi; i++) {
        const double x = P->px[P->perm[i]], y = P->py[P->perm[i]];
        x0 = x < x0 ? x : x0;
        x1 = x > x1 ? x : x1;
        y0 = y < y0 ? y : y0;
        y1 = y > y1 ? y : y1;
    }
    d = (y1 - y0) > (x1 - x0);
    mid = lo + (hi - lo) / 2;
    select_kth(P->perm, lo, hi, mid, d ? P->py : P->px);
    P->dim[mid] = (unsigned char)d;
    build(P, lo, mid);
    build(P, mid + 1, hi);
}

void core_path_tree(const CorePath *P)
{
    long i, j;
    for (i = 0; i < P->n_paths; i++) {
        for (j = P->start[i]; j < P->start[i] + P->count[i]; j++) {
            P->perm[j] = j;
            P->dim[j] = 0;
        }
        build(P, P->start[i], P->start[i] + P->count[i]);
        for (j = P->start[i]; j < P->start[i] + P->count[i]; j++) { /* in tree order */
            P->tx[j] = P->px[P->perm[j]];
            P->ty[j] = P->py[P->perm[j]];
        }
    }
}

typedef struct Search {
    double x, y, best;
    long k;
    int tie;
} Search;

/* vertex v at (vx, vy): the best so far if nearer, a tie if as near */
static inline void visit(Search *S, long v, double vx, double vy)
{
    const double dx = S->x - vx, dy = S->y - vy;
    const double d2 = dx * dx + dy * dy;
    if (d2 < S->best) {
        S->best = d2;
        S->k = v;
        S->tie = 0;
    } else if (d2 == S->best && v != S->k) {
        S->tie = 1;
    }
}

/* the node lo .. hi of the tree (positions in tree order: vertex perm[i] at tx[i], ty[i]) */
static void nearest(const CorePath *P, Search *S, long lo, long hi)
{
    long mid, i;
    double diff;
    if (hi - lo <= LEAF) {
        for (i = lo; i < hi; i++) {
            visit(S, P->perm[i], P->tx[i], P->ty[i]);
        }
        return;
    }
    mid = lo + (hi - lo) / 2;
    visit(S, P->perm[mid], P->tx[mid], P->ty[mid]);
    diff = P->dim[mid] ? S->y - P->ty[mid] : S->x - P->tx[mid];
    if (diff < 0.0) { /* the near side first; the far one unless it is farther than the best */
        nearest(P, S, lo, mid);
        if (diff * diff <= S->best) {
            nearest(P, S, mid + 1, hi);
        }
    } else {
        nearest(P, S, mid + 1, hi);
        if (diff * diff <= S->best) {
            nearest(P, S, lo, mid);
        }
    }
}

/* numpy's clip(u, 0, 1): a NaN stays NaN */
static double clip01(double u)
{
    u = u != u ? u : (u > 0.0 ? u : 0.0);
    return u != u ? u : (u < 1.0 ? u : 1.0);
}

/* PathDistance._signed of one point at its nearest vertex k of path `path` */
static double signed_at(const CorePath *P, long path, long k, double x, double y)
{
    const long lo = P->start[path], hi = P->last[path];
    double best = INFINITY, result = 0.0;
    int c;
    for (c = 0; c < 2; c++) { /* the segment before and after the nearest vertex */
        long j0 = k - 1 + c;
        double ax, ay, dx, dy, length2, u, rx, ry, length, e_chord, along, e, dist;
        j0 = j0 < lo ? lo : (j0 > hi ? hi : j0);
        ax = P->px[j0];
        ay = P->py[j0];
        dx = P->px[j0 + 1] - ax;
        dy = P->py[j0 + 1] - ay;
        length2 = dx * dx + dy * dy;
        u = clip01(((x - ax) * dx + (y - ay) * dy) / length2);
        u = length2 > 0.0 ? u : 0.0;
        rx = x - (ax + u * dx);
        ry = y - (ay + u * dy);
        length = sqrt(length2);
        e_chord = length > 0.0 ? (rx * dy - ry * dx) / length : hypot(rx, ry);
        along = length > 0.0 ? fabs((rx * dx + ry * dy) / length) : 0.0;
        e = e_chord - 0.5 * P->kappa[j0] * length2 * u * (1.0 - u);
        dist = hypot(e, along); /* numpy's hypot is the C library's */
        if (dist < best) {
            best = dist;
            result = e < 0.0 ? -dist : dist;
        }
    }
    return result;
}

long core_path_distance(const CorePath *P, long steps, long n_runs, const double *x,
                        const double *y, long stride, const long *which, long *hint,
                        const unsigned char *alive, long alive_stride, double *out, long *ties)
{
    long b, r, n_ties = 0;
    for (b = 0; b < steps; b++) {
        for (r = 0; r < n_runs; r++) {
            const double qx = x[b * stride + r], qy = y[b * stride + r];
            const long path = which[r], lo = P->start[path], hi = lo + P->count[path];
            Search S;
            if (alive != NULL && !alive[b * alive_stride + r]) {
                out[b * n_runs + r] = 0.0;
                continue;
            }
            if (!(isfinite(qx) && isfinite(qy))) {
                out[b * n_runs + r] = NAN;
                continue;
            }
            S.x = qx;
            S.y = qy;
            S.best = INFINITY;
            S.k = -1;
            S.tie = 0;
            if (hint != NULL && hint[r] >= lo && hint[r] < hi) { /* and its neighbours */
                long v;
                for (v = hint[r] - 2 < lo ? lo : hint[r] - 2; v <= hint[r] + 2 && v < hi; v++) {
                    visit(&S, v, P->px[v], P->py[v]);
                }
            }
            nearest(P, &S, lo, hi);
            if (hint != NULL) {
                hint[r] = S.k;
            }
            if (S.tie) {
                ties[n_ties++] = b * n_runs + r;
                out[b * n_runs + r] = NAN;
            } else {
                out[b * n_runs + r] = signed_at(P, path, S.k, qx, qy);
            }
        }
    }
    return n_ties;
}

void core_path_signed_at(const CorePath *P, long n, const double *x, const double *y,
                         const long *which, const long *k, double *out)
{
    long i;
    for (i = 0; i < n; i++) {
        out[i] = signed_at(P, which[i], k[i], x[i], y[i]);
    }
}

/* numpy's maximum: a NaN on either side wins */
static double nanmax(double m, double a)
{
    return m != m ? m : (a != a || a > m ? a : m);
}

void core_metrics_add(const CoreMetrics *M, long k0, long steps, const double *const *rows,
                      const long *strides, const double *contour, const unsigned char *alive,
                      long alive_stride)
{
    const long n = M->n_runs, k1 = k0 + steps;
    long r, b, j;
    int a;
    for (r = 0; r < n; r++) {
        const long ref = M->which[r];
        double *peak = M->peak + M->peak_off[ref] + M->column[r];
        const long members = M->members[ref];
        for (b = 0; b < steps; b++) { /* in step order: the sums of adding each step alone */
            const double signal[3] = {rows[0][b * strides[0] + r], rows[1][b * strides[1] + r],
                                      contour[b * n + r]};
            int s, hit = 0;
            if (!alive[b * alive_stride + r]) { /* counted as 0: adds nothing */
                continue;
            }
            for (s = 0; s < 3; s++) {
                const double e = signal[s] * M->um, abs_e = fabs(e);
                M->sum_abs[s * n + r] = M->sum_abs[s * n + r] + abs_e;
                M->sum_sq[s * n + r] = M->sum_sq[s * n + r] + e * e;
                M->max_abs[s * n + r] = nanmax(M->max_abs[s * n + r], abs_e);
            }
            for (a = 0; a < M->n_axes; a++) {
                hit |= fabs(rows[2 + a][b * strides[2 + a] + r]) >= M->limit[a * n + r];
            }
            M->saturated[r] = M->saturated[r] + (double)hit;
        }
        /* the reversal windows of its reference that the steps reach: the peak |e_contour| */
        for (j = M->win_off[ref]; j < M->win_off[ref + 1]; j++) {
            const long lo = M->win_lo[j], hi = M->win_hi[j];
            double *at = peak + (j - M->win_off[ref]) * members;
            if (hi < k0 || lo >= k1) {
                continue;
            }
            for (b = (lo > k0 ? lo : k0) - k0; b < (hi + 1 < k1 ? hi + 1 : k1) - k0; b++) {
                if (alive[b * alive_stride + r]) {
                    *at = nanmax(*at, fabs(contour[b * n + r] * M->um));
                }
            }
        }
    }
}
