/* The modal frequency response's reciprocals (modal.h): what numpy computes for
 * 1.0 / (z[..., None] - lam[:, None, :]) in orchestration/tuning/constraints.py's
 * _modal_response, element by element: the complex subtraction (each part's), then numpy's
 * complex division (its loops.c.src: Smith's method, the branch on the larger part of the
 * divisor) of 1 + 0j, every operation written as numpy's is, 0 * rat included (it is -0, NaN
 * or 0 and the compiler may not drop it). */
#include <math.h>

#include "common.h"
#include "modal.h"

/* 1 / (dr + i di) as numpy's complex divide of 1 + 0j: with the divisor's larger part
   `den` and the other `num`, rat = num / den and scl = 1 / (den + num * rat) in both of
   numpy's branches, which differ only in how the quotient's parts are formed; both are
   formed and one kept, so that the loop has no branch the data decides (the divisor 0, where
   numpy divides by |dr|, apart). */
static void reciprocal(double dr, double di, double *out)
{
    const double nr = 1.0, ni = 0.0;
    const double ar = fabs(dr), ai = fabs(di);
    const int real_larger = ar >= ai;
    const double num = real_larger ? di : dr, den = real_larger ? dr : di;
    const double rat = num / den;
    const double scl = 1.0 / (den + num * rat);
    const double r1 = (nr + ni * rat) * scl, i1 = (ni - nr * rat) * scl;
    const double r2 = (nr * rat + ni) * scl, i2 = (ni * rat - nr) * scl;
    out[0] = real_larger ? r1 : r2;
    out[1] = real_larger ? i1 : i2;
    if (ar == 0 && ai == 0) {
        out[0] = nr / ar;
        out[1] = ni / ar;
    }
}

void core_modal_reciprocals(long g, long f, long n, int per_loop, const double *z,
                            const double *lambda, double *out)
{
    for (long a = 0; a < g; a++) {
        const double *lam = lambda + 2 * a * n;
        const double *za = z + (per_loop ? 2 * a * f : 0);
        for (long k = 0; k < f; k++) {
            const double zr = za[2 * k], zi = za[2 * k + 1];
            double *o = out + 2 * (a * f + k) * n;
            for (long j = 0; j < n; j++) {
                reciprocal(zr - lam[2 * j], zi - lam[2 * j + 1], o + 2 * j);
            }
        }
    }
}
