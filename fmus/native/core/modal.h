/* The tuning's |S| peaks in C (modal.c; orchestration/tuning/constraints.py): the pieces of
 * the modal frequency response S(z) = I + D + sum_j R_j / (z - lambda_j) that cost the most in
 * numpy, each numpy's own operations in its order, so the same bits
 * (tests/native/test_core_modal.py). */
#ifndef CONTOURING_MODAL_H
#define CONTOURING_MODAL_H

/* 1 / (z - lambda) of stacked loops, complex numbers as (re, im) pairs: z of shape (g, f)
   (per_loop: 1), or (1, f), one grid for all loops (per_loop: 0); lambda (g, n), out (g, f,
   n), out[a, k, j] = 1 / (z[a, k] - lambda[a, j]): numpy's subtraction and its division of
   1 + 0j (Smith's method, numpy's order of operations). */
void core_modal_reciprocals(long g, long f, long n, int per_loop, const double *z,
                            const double *lambda, double *out);

#endif
