/* The reference table of components/table.py in C, read as Python reads it: what the player
 * (player.c) and the repetitive controller (repetitive.c) play.
 *
 * The table (CSV) is read as components.table.read reads it: the header names the columns in
 * any order, each optionally followed by its unit ("q_ref.x [m]"); a UTF-8 byte-order mark,
 * blank lines and lines starting with '#' are skipped; every value a finite number (strtod,
 * correctly rounded as Python's float()); the time column starts at 0 and is uniform
 * (components.table.time_grid: kept within a few ulp + 1e-9 Ts, replaced by k Ts within
 * 1e-6 Ts, else refused).  The messages are Python's.
 */
#include "table.h"

#include "common.h" /* FMA contraction off and doubles rounded as Python's, in any build */

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TIME_TOLERANCE 1e-6
#define EXACT_TOLERANCE 1e-9

static const char *const COLUMNS[TABLE_NCOL] = {"t", "s", "q_ref.x", "q_ref.y",
                                          "v_ref.x", "v_ref.y", "a_ref.x", "a_ref.y"};
static const char *const UNITS[TABLE_NCOL] = {"s", "m", "m", "m", "m/s", "m/s", "m/s2", "m/s2"};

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
    int index[TABLE_NCOL], nf, c, i;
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
    for (c = 0; c < TABLE_NCOL; c++) index[c] = -1;
    for (i = 0; i < nf; i++) {
        char *label = fields[i], *bracket = strstr(label, " ["), *name, *unit = NULL;
        if (bracket) {
            *bracket = '\0';
            unit = strip(bracket + 2);
            if (unit[0] && unit[strlen(unit) - 1] == ']') unit[strlen(unit) - 1] = '\0';
            unit = strip(unit);
        }
        name = strip(label);
        for (c = 0; c < TABLE_NCOL; c++) {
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
    for (c = 0; c < TABLE_NCOL; c++)
        if (index[c] < 0) {
            snprintf(msg, n, "reference table '%s' lacks column %s", path, COLUMNS[c]);
            return 0;
        }
    for (c = 0; c < TABLE_NCOL; c++) columns[c] = malloc((size_t)cap * sizeof(double));
    for (c = 0; c < TABLE_NCOL; c++)
        if (columns[c] == NULL) return fail(msg, n, path, "does not fit in memory");
    while ((line = next_line(&cursor)) != NULL) {
        nf = split(line, fields, 256);
        if (count == cap) {
            cap *= 2;
            for (c = 0; c < TABLE_NCOL; c++) {
                double *grown = realloc(columns[c], (size_t)cap * sizeof(double));
                if (grown == NULL) return fail(msg, n, path, "does not fit in memory");
                columns[c] = grown;
            }
        }
        for (c = 0; c < TABLE_NCOL; c++) {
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
    *period_out = t[rows - 1] / (double)(rows - 1); /* the blocks' period */
    return 1;
}

int table_read(const char *path, Table *table, char *msg, size_t n) {
    size_t size = 0;
    int ok;
    char *text = read_file(path, &size);
    memset(table, 0, sizeof *table);
    if (text == NULL) {
        snprintf(msg, n, "reference table '%s' cannot be read as a UTF-8 text file", path);
        return 0;
    }
    ok = parse(text, path, table->columns, &table->rows, msg, n) &&
         time_grid(table->columns[0], table->rows, path, &table->period, msg, n);
    free(text);
    if (!ok) table_free(table);
    return ok;
}

void table_free(Table *table) {
    int c;
    for (c = 0; c < TABLE_NCOL; c++) free(table->columns[c]);
    memset(table, 0, sizeof *table);
}

int table_copy(long rows, const double *const *columns, Table *table, char *msg, size_t n) {
    int c;
    memset(table, 0, sizeof *table);
    if (rows < 2) {
        snprintf(msg, n, "the reference table needs at least 2 rows, got %ld", rows);
        return 0;
    }
    for (c = 0; c < TABLE_NCOL; c++) {
        table->columns[c] = malloc((size_t)rows * sizeof(double));
        if (table->columns[c] == NULL) {
            snprintf(msg, n, "out of memory for a reference table of %ld rows", rows);
            table_free(table);
            return 0;
        }
        memcpy(table->columns[c], columns[c], (size_t)rows * sizeof(double));
    }
    table->rows = rows;
    table->period = table->columns[0][rows - 1] / (double)(rows - 1); /* as the blocks' */
    return 1;
}
