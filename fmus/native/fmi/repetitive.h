/* The repetitive controller (repetitive.c): the ModelDesc hooks of the RepetitiveControl FMU,
 * a table block with memory.  p is RepetitiveControl_layout.h's (lap_period, gain, lead,
 * taps, v_ahead, a_ahead); u = {q.x, q.y}; y = (q_ref.x, q_ref.y, v_ref.x, v_ref.y, a_ref.x,
 * a_ref.y). */
#ifndef CONTOURING_REPETITIVE_H
#define CONTOURING_REPETITIVE_H

#include <stddef.h>

/* The block on the table at `path` with the parameters p, at time 0 with an empty lap
   memory; NULL with a one-line message. */
void *repetitive_load(const char *path, const double *p, char *msg, size_t msglen);
/* The same on a table handed over in memory (table.h's table_copy: `rows` rows of its
   TABLE_NCOL columns): the direct and batch backends' block on the core. */
void *repetitive_load_columns(long rows, const double *const *columns, const double *p,
                              char *msg, size_t msglen);
void repetitive_unload(void *data);
/* The outputs before the first step (row 0, no correction). */
void repetitive_outputs(const void *data, double *y);
/* One step: the error of sample n recorded from u, the outputs of sample n in y. */
void repetitive_step(void *data, const double *u, double h, double *y);
/* The memory a step changes (the step counter and the lap memory), for an FMU state. */
size_t repetitive_memory_size(const void *data);
void repetitive_save(const void *data, void *into);
void repetitive_restore(void *data, const void *from);

/* The binomial weights w_k = comb(2m, k) / 4.0**m, k = 0 .. 2m, as Python computes them
   (components.learning.binomial); 0 when m is beyond what a double holds (m > 511) or
   there is no memory.  Exported for the tests. */
int repetitive_binomial(int m, double *w);

#endif
