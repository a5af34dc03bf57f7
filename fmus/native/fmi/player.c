/* The reference player of the TrajectoryReference FMU in C: components/reference.py and the
 * look-ahead of components/table.py, bit for bit.
 *
 * The table is read as Python reads it (table.c, components.table.read).  The look-ahead of
 * Section 3.3 is components.table.shift: row k of velocity and acceleration is the column's
 * row k + ahead (clamped), a fraction interpolating (1 - f) c_i + f c_(i+1).  The output of a
 * step at t is row k = round(t / Ts) (ties to even, as Python's round), clamped to the
 * table.  The same operations in the same order, no contraction (common.h's pragma: a
 * build from sources/ without -ffp-contract=off, as fmpy compile's, keeps the bits).
 */
#include "player.h"

#include "table.h"

#include "common.h" /* FMA contraction off and doubles rounded as Python's, in any build */

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NSIG 6
#define MAX_LOOK_AHEAD 10.0

typedef struct Player {
    long n;        /* rows */
    double period; /* times[-1] / (n - 1) */
    double *rows;  /* n x NSIG outputs, the look-ahead applied */
} Player;

/* components.table.shift of one column into the output column `out` of the rows. */
static void shift(const double *column, long rows, double ahead, double *out, int stride) {
    long last = rows - 1, k;
    double whole = floor(ahead), frac = ahead - whole;
    long w = (long)whole;
    for (k = 0; k <= last; k++) {
        double a = column[k + w < last ? k + w : last];
        if (frac != 0.0) {
            double b = column[k + w + 1 < last ? k + w + 1 : last];
            a = (1.0 - frac) * a + frac * b;
        }
        out[k * stride] = a;
    }
}

void *player_load(const char *path, const double *p, char *msg, size_t n) {
    static const char *const NAMES[2] = {"v_ahead", "a_ahead"};
    Table table;
    int c;
    Player *player;
    for (c = 0; c < 2; c++)
        if (p[c] > MAX_LOOK_AHEAD) {
            snprintf(msg, n, "parameter '%s' must be at most %g samples, got %.17g", NAMES[c],
                     MAX_LOOK_AHEAD, p[c]);
            return NULL;
        }
    if (!table_read(path, &table, msg, n)) return NULL;
    player = malloc(sizeof *player);
    if (player) {
        player->n = table.rows;
        player->period = table.period;
        player->rows = malloc((size_t)table.rows * NSIG * sizeof(double));
        if (player->rows == NULL) {
            free(player);
            player = NULL;
        }
    }
    if (player) {
        for (c = 0; c < NSIG; c++) { /* q_ref: 0 ahead; v_ref: v_ahead; a_ref: a_ahead */
            double ahead = c < 2 ? 0.0 : p[c < 4 ? 0 : 1];
            shift(table.columns[TABLE_Q + c], table.rows, ahead, player->rows + c, NSIG);
        }
    } else {
        snprintf(msg, n, "reference table '%s' does not fit in memory", path);
    }
    table_free(&table);
    return player;
}

void player_unload(void *data) {
    Player *player = data;
    if (player == NULL) return;
    free(player->rows);
    free(player);
}

void player_play(const void *data, double t, double *y) {
    const Player *player = data;
    double k = nearbyint(t / player->period); /* Python's round: ties to even */
    long row;
    if (!(k > 0.0)) k = 0.0;
    if (k > (double)(player->n - 1)) k = (double)(player->n - 1);
    row = (long)k;
    memcpy(y, player->rows + row * NSIG, NSIG * sizeof(double));
}
