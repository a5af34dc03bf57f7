/* The batch's running metrics in C (metrics.c; orchestration/engines/batch_metrics.py): the
 * true contour error of orchestration/results/metrics.py:PathDistance and the sums, maxima,
 * saturated steps and reversal peaks of BatchMetrics.flush, with the same operations in the
 * same order, so the same bits (tests/batch/test_batch_metrics_core.py). */
#ifndef CONTOURING_METRICS_H
#define CONTOURING_METRICS_H

/* The reference paths: path i's vertices are px, py, kappa [start[i], start[i] + count[i]),
   its last segment's first vertex last[i] (PathDistance's arrays); its k-d tree the vertices'
   indices perm[start[i] ..] in tree order with each node's split coordinate dim[...] (0: x,
   1: y) and the vertices' coordinates in that order tx, ty, made by core_path_tree. */
typedef struct CorePath {
    long n_paths;
    const long *start, *count, *last;
    const double *px, *py, *kappa;
    long *perm;
    unsigned char *dim;
    double *tx, *ty;
} CorePath;

/* The k-d tree of every path of P (P->perm and P->dim written). */
void core_path_tree(const CorePath *P);

/* The signed distance of PathDistance for points (b, r), b < steps, r < n_runs, at x[b *
   stride + r], y[b * stride + r], run r to path which[r], into out[b * n_runs + r].  The
   nearest vertex is the one of least squared distance dx * dx + dy * dy (scipy's cKDTree's
   sum); hint[r] (-1: none) is run r's last one, a first guess, updated.  A point whose least
   squared distance two vertices share (the tree picks one of them its own way) is not
   measured: its flat index b * n_runs + r goes to ties[] and the count is returned, for the
   caller to measure at the vertex scipy picks (core_path_signed_at).  Points of a dead run
   (alive[b * alive_stride + r] == 0; alive NULL: all alive) give 0; a non-finite point NaN. */
long core_path_distance(const CorePath *P, long steps, long n_runs, const double *x,
                        const double *y, long stride, const long *which, long *hint,
                        const unsigned char *alive, long alive_stride, double *out, long *ties);

/* The signed distance of point i (x[i], y[i]) to path which[i] at the nearest vertex k[i]. */
void core_path_signed_at(const CorePath *P, long n, const double *x, const double *y,
                         const long *which, const long *k, double *out);

/* What BatchMetrics accumulates per run (arrays of n_runs, or (rows, n_runs)). */
typedef struct CoreMetrics {
    long n_runs, n_axes;
    double um;                          /* metres to the metrics' unit (orchestration.metric_keys.UM) */
    const long *which, *column;
    double *sum_abs, *sum_sq, *max_abs; /* (3, n_runs): e_n, e_t, e_contour [um] */
    double *saturated;                  /* steps with either axis at its limit */
    const double *limit;                /* (n_axes, n_runs) [A] */
    const long *win_off;                /* reference i's windows: win_off[i] .. win_off[i+1]-1 */
    const long *win_lo, *win_hi;        /* each window's first and last step */
    const long *peak_off;               /* reference i's peaks at peak + peak_off[i] */
    const long *members;                /* (windows, members[i]) */
    double *peak;
} CoreMetrics;

/* Steps k0 .. k0 + steps - 1 added (BatchMetrics.flush): step b of signal i at rows[i] +
   b * strides[i] (e_n, e_t [m], then the applied current of each axis [A]), the true contour
   error [m] at contour + b * n_runs, the run alive at alive[b * alive_stride + r]. */
void core_metrics_add(const CoreMetrics *M, long k0, long steps, const double *const *rows,
                      const long *strides, const double *contour, const unsigned char *alive,
                      long alive_stride);

#endif
