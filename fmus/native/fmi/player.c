/* The reference player of the TrajectoryReference FMU in C: components/reference.py and the
 * table format and look-ahead of components/table.py, bit for bit.
 *
 * The table (CSV, the format of components/table.py) is read as Python reads it: the header
 * names the columns in any order, each optionally followed by its unit ("q_ref.x [m]"); a
 * UTF-8 byte-order mark, blank lines and lines starting with '#' are skipped; every value
 * a finite number (strtod, correctly rounded as Python's float()); the time column starts
 * at 0 and is uniform (components.table.time_grid: kept within a few ulp + 1e-9 Ts,
 * replaced by k Ts within 1e-6 Ts, else refused).  The look-ahead of Section 3.3 is
 * components.table.shift: row k of velocity and acceleration is the column's row
 * k + ahead (clamped), a fraction interpolating (1 - f) c_i + f c_(i+1).  The output of a
 * step at t is row k = round(t / Ts) (ties to even, as Python's round), clamped to the
 * table.  The same operations in the same order, no contraction (common.h's pragma: a
 * build from sources/ without -ffp-contract=off, as fmpy compile's, keeps the bits).
 */
#include "player.h"

#include "common.h" /* FMA contraction off and doubles rounded as Python's, in any build */

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NCOL 8
#define NSIG 6
#define MAX_LOOK_AHEAD 10.0
#define TIME_TOLERANCE 1e-6
#define EXACT_TOLERANCE 1e-9

static const char *const COLUMNS[NCOL] = {"t", "s", "q_ref.x", "q_ref.y",
                                          "v_ref.x", "v_ref.y", "a_ref.x", "a_ref.y"};
static const char *const UNITS[NCOL] = {"s", "m", "m", "m", "m/s", "m/s", "m/s2", "m/s2"};

typedef struct Player {
    long n;        /* rows */
    double period; /* times[-1] / (n - 1) */
    double *rows;  /* n x NSIG outputs, the look-ahead applied */
} Player;

static char *read_file(const char *path, size_t *size) {
    FILE *f = fopen(path, "rb");
    char *text = NULL;
    long n;
    if (f == NULL) return NULL;
    if (fseek(f, 0, SEEK_END) == 0 && (n = ftell(f)) >= 0 && fseek(f, 0, SEEK_SET) == 0) {
        text = malloc((size_t)n + 1);
        if (text && fread(text, 1, (size_t)n, f) != (size_t)n) {
            free(text);
            text = NULL;
        }
        if (text) {
            text[n] = '\0';
            *size = (size_t)n;
        }
    }
    fclose(f);
    return text;
}

static char *strip(char *s) {
    char *end;
    while (*s == ' ' || *s == '\t' || *s == '\r') s++;
    end = s + strlen(s);
    while (end > s && (end[-1] == ' ' || end[-1] == '\t' || end[-1] == '\r')) *--end = '\0';
    if (end - s >= 2 && s[0] == '"' && end[-1] == '"') {
        end[-1] = '\0';
        s++;
    }
    return s;
}

/* Split `line` at commas in place; up to `max` fields; returns their number. */
static int split(char *line, char **fields, int max) {
    int n = 0;
    char *at = line;
    while (n < max) {
        char *comma = strchr(at, ',');
        fields[n++] = at;
        if (comma == NULL) break;
        *comma = '\0';
        at = comma + 1;
    }
    return n;
}

/* The next line that is neither blank nor a comment, NUL-terminated in place; NULL at the end. */
static char *next_line(char **cursor) {
    while (*cursor && **cursor) {
        char *line = *cursor, *end = strchr(line, '\n'), *s = line;
        if (end) {
            *end = '\0';
            *cursor = end + 1;
        } else {
            *cursor = line + strlen(line);
        }
        while (*s == ' ' || *s == '\t' || *s == '\r') s++;
        if (*s != '\0' && *s != '#') return line;
    }
    return NULL;
}

static int fail(char *msg, size_t n, const char *path, const char *what) {
    snprintf(msg, n, "reference table '%s' %s", path, what);
    return 0;
}

/* The columns of the table (columns[c][k]) and its row count; 0 with a message on a fault. */
static int parse(char *text, const char *path, double **columns, long *rows, char *msg, size_t n) {
    char *cursor = text, *line, *fields[256];
    int index[NCOL], nf, c, i;
    long cap = 1024, count = 0;
    if ((unsigned char)text[0] == 0xEF && (unsigned char)text[1] == 0xBB &&
        (unsigned char)text[2] == 0xBF)
        cursor += 3;
    line = next_line(&cursor);
    if (line == NULL) return fail(msg, n, path, "is empty, not a numeric CSV table");
    if (strchr(line, ',') == NULL && (strchr(line, ';') || strchr(line, '\t')))
        return fail(msg, n, path, ": expected commas between values (save it as CSV with ',' "
                    "separators and '.' decimals)");
    nf = split(line, fields, 256);
    for (c = 0; c < NCOL; c++) index[c] = -1;
    for (i = 0; i < nf; i++) {
        char *label = fields[i], *bracket = strstr(label, " ["), *name, *unit = NULL;
        if (bracket) {
            *bracket = '\0';
            unit = strip(bracket + 2);
            if (unit[0] && unit[strlen(unit) - 1] == ']') unit[strlen(unit) - 1] = '\0';
            unit = strip(unit);
        }
        name = strip(label);
        for (c = 0; c < NCOL; c++) {
            if (strcmp(name, COLUMNS[c]) != 0) continue;
            if (unit && unit[0] && strcmp(unit, UNITS[c]) != 0 &&
                !(strcmp(unit, "m/s^2") == 0 && strcmp(UNITS[c], "m/s2") == 0)) {
                snprintf(msg, n, "reference table '%s': column %s is in %s, expected %s", path,
                         name, unit, UNITS[c]);
                return 0;
            }
            if (index[c] < 0) index[c] = i;
        }
    }
    for (c = 0; c < NCOL; c++)
        if (index[c] < 0) {
            snprintf(msg, n, "reference table '%s' lacks column %s", path, COLUMNS[c]);
            return 0;
        }
    for (c = 0; c < NCOL; c++) columns[c] = malloc((size_t)cap * sizeof(double));
    for (c = 0; c < NCOL; c++)
        if (columns[c] == NULL) return fail(msg, n, path, "does not fit in memory");
    while ((line = next_line(&cursor)) != NULL) {
        nf = split(line, fields, 256);
        if (count == cap) {
            cap *= 2;
            for (c = 0; c < NCOL; c++) {
                double *grown = realloc(columns[c], (size_t)cap * sizeof(double));
                if (grown == NULL) return fail(msg, n, path, "does not fit in memory");
                columns[c] = grown;
            }
        }
        for (c = 0; c < NCOL; c++) {
            char *field, *end;
            double v;
            if (index[c] >= nf) {
                snprintf(msg, n, "reference table '%s', sample %ld: expected numbers in columns "
                         "t, s, q_ref.*, v_ref.*, a_ref.*", path, count);
                return 0;
            }
            field = strip(fields[index[c]]);
            v = strtod(field, &end);
            if (end == field || *strip(end) != '\0') {
                snprintf(msg, n, "reference table '%s', sample %ld: column %s holds '%s', not a "
                         "number", path, count, COLUMNS[c], field);
                return 0;
            }
            if (!isfinite(v)) {
                snprintf(msg, n, "reference table '%s', sample %ld: column %s holds %s, not "
                         "finite (every value must be a finite number, no NaN or infinity)",
                         path, count, COLUMNS[c], field);
                return 0;
            }
            columns[c][count] = v;
        }
        count++;
    }
    *rows = count;
    return 1;
}

static double ulp(double x) { return nextafter(x, INFINITY) - x; }

/* components.table.time_grid: the period, the time column replaced by k Ts if need be. */
static int time_grid(double *t, long rows, const char *path, double *period_out, char *msg,
                     size_t n) {
    double period, worst = 0.0;
    long k, at = 0;
    if (rows < 2) return fail(msg, n, path, "needs at least 2 rows");
    if (t[0] != 0.0) return fail(msg, n, path, ": column t must start at 0 s");
    period = t[rows - 1] / (double)(rows - 1);
    if (!(period > 0.0)) return fail(msg, n, path, ": column t must increase");
    for (k = 0; k < rows; k++) {
        double off = fabs(t[k] - (double)k * period) - 4.0 * ulp((double)k * period);
        if (off > worst) {
            worst = off;
            at = k;
        }
    }
    if (worst > TIME_TOLERANCE * period) {
        snprintf(msg, n, "reference table '%s': column t must be uniformly spaced (t_k = k Ts "
                 "within 1e-06 Ts): sample %ld is %.3g Ts off", path, at, worst / period);
        return 0;
    }
    if (worst > EXACT_TOLERANCE * period) {
        char text[40];
        double rounded;
        int all = 1;
        snprintf(text, sizeof text, "%.12g", period);
        rounded = strtod(text, NULL);
        for (k = 0; k < rows && all; k++)
            all = fabs(t[k] - (double)k * rounded) <= TIME_TOLERANCE * rounded;
        if (all) period = rounded;
        for (k = 0; k < rows; k++) t[k] = (double)k * period;
    }
    *period_out = t[rows - 1] / (double)(rows - 1); /* ReferencePlayer.period */
    return 1;
}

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
    double *columns[NCOL] = {NULL};
    double period = 0.0;
    long rows = 0;
    size_t size = 0;
    int c, ok;
    char *text;
    Player *player;
    for (c = 0; c < 2; c++)
        if (p[c] > MAX_LOOK_AHEAD) {
            snprintf(msg, n, "parameter '%s' must be at most %g samples, got %.17g", NAMES[c],
                     MAX_LOOK_AHEAD, p[c]);
            return NULL;
        }
    text = read_file(path, &size);
    if (text == NULL) {
        snprintf(msg, n, "reference table '%s' cannot be read as a UTF-8 text file", path);
        return NULL;
    }
    ok = parse(text, path, columns, &rows, msg, n) &&
         time_grid(columns[0], rows, path, &period, msg, n);
    free(text);
    player = ok ? malloc(sizeof *player) : NULL;
    if (player) {
        player->n = rows;
        player->period = period;
        player->rows = malloc((size_t)rows * NSIG * sizeof(double));
        if (player->rows == NULL) {
            free(player);
            player = NULL;
        }
    }
    if (player) {
        for (c = 0; c < NSIG; c++) { /* q_ref: 0 ahead; v_ref: v_ahead; a_ref: a_ahead */
            double ahead = c < 2 ? 0.0 : p[c < 4 ? 0 : 1];
            shift(columns[2 + c], rows, ahead, player->rows + c, NSIG);
        }
    } else if (ok) {
        snprintf(msg, n, "reference table '%s' does not fit in memory", path);
    }
    for (c = 0; c < NCOL; c++) free(columns[c]);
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
