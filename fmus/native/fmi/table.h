/* The reference table of components/table.py read in C (table.c): the columns the player
 * (player.c) and the repetitive controller (repetitive.c) play, and the table's period. */
#ifndef CONTOURING_TABLE_H
#define CONTOURING_TABLE_H

#include <stddef.h>

/* The columns, in this order: t, s, q_ref.x, q_ref.y, v_ref.x, v_ref.y, a_ref.x, a_ref.y
   (column TABLE_Q + i is output i of the players: SIGNALS' order). */
#define TABLE_NCOL 8
#define TABLE_Q 2

typedef struct Table {
    long rows;
    double period;            /* times[-1] / (rows - 1), the times on their grid */
    double *columns[TABLE_NCOL]; /* columns[c][k], row k of column c */
} Table;

/* The table at `path` into `table` (1), or 0 with a one-line message (Python's) and nothing
   held. */
int table_read(const char *path, Table *table, char *msg, size_t msglen);
/* A copy of a table handed over in memory (`rows` rows of the TABLE_NCOL columns, in that
   order, already on their time grid: components.table's columns as a Python block takes
   them), the period its last time over rows - 1 as the Python blocks compute it; 0 with a
   one-line message and nothing held. */
int table_copy(long rows, const double *const *columns, Table *table, char *msg, size_t n);
void table_free(Table *table);

#endif
