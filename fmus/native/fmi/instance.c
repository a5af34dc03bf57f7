/* The FMI semantics of a native FMU, shared by the FMI 2.0 and FMI 3.0 entry points (model.h).
 *
 * What a host relies on, and what the pythonfmu FMU of the same block does:
 * - the state machine: every call names the modes it is allowed in (instance_allowed) and
 *   returns error, logging why, in any other;
 * - parameters (variability fixed) are set before exitInitializationMode only, each checked
 *   against its declared range (the layout header's MIN, MAX, MIN_OPEN, choices) at set;
 * - doStep refuses (discard, the reason logged at status error, the step not taken) a
 *   non-positive step, a fixed-step block's step other than its sample period, a NaN or
 *   infinite input (naming it); an error inside the model stops the instance (every later
 *   step refused), as the pythonfmu FMU's does;
 * - reset restores the start values: the same run again;
 * - the FMU state is the block's memory x (a table block's: its step counter and lap
 *   memory) with the inputs, outputs, time and mode (state.c).
 * Each instance owns all it uses (no static mutable data): any number run in one process.
 */
#include "model.h"

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define STEP_TOLERANCE 1.0e-9

static const char *const MODE_NAMES[] = {"instantiated", "initialization mode", "step mode",
                                         "terminated", "error"};
static const char *const CATEGORIES[] = {"logAll", "logStatusWarning", "logStatusDiscard",
                                         "logStatusError", "logStatusFatal"};

void inst_log(Instance *inst, int status, const char *fmt, ...) {
    char message[1024];
    va_list args;
    if (inst == NULL || inst->log == NULL || (status == ST_OK && !inst->logging_on)) return;
    va_start(args, fmt);
    vsnprintf(message, sizeof message, fmt, args);
    va_end(args);
    inst->log(inst, status, CATEGORIES[status < 0 || status > 4 ? 4 : status], message);
}

/* A double as Python's repr writes it: the shortest of 15, 16, 17 digits that reads back. */
static const char *repr(double v, char *buf, size_t n) {
    int digits;
    for (digits = 15; digits <= 17; digits++) {
        snprintf(buf, n, "%.*g", digits, v);
        if (!isfinite(v) || strtod(buf, NULL) == v) break;
    }
    return buf;
}

static char *copy_text(const char *text) {
    size_t n = strlen(text ? text : "") + 1;
    char *out = malloc(n);
    if (out) memcpy(out, text ? text : "", n);
    return out;
}

void instance_drop_data(Instance *inst) {
    if (inst->data && inst->m->unload) inst->m->unload(inst->data);
    inst->data = NULL;
    inst->outputs_ready = 0;
}

static void set_start_values(Instance *inst) {
    const ModelDesc *m = inst->m;
    int i;
    for (i = 0; i < m->np; i++) inst->p[i] = m->p_start[i];
    for (i = 0; i < m->nu; i++) inst->u[i] = m->u_start ? m->u_start[i] : 0.0;
    for (i = 0; i < m->ny; i++) inst->y[i] = 0.0;
    for (i = 0; i < m->nx; i++) inst->x[i] = 0.0;
    for (i = 0; i < m->ntext; i++) {
        free(inst->text[i]);
        inst->text[i] = copy_text(m->text_start[i]);
    }
    instance_drop_data(inst);
    inst->time = 0.0;
    inst->failed = 0;
    inst->failure[0] = '\0';
    inst->mode = MODE_INSTANTIATED;
}

static double *doubles(int n) { return calloc((size_t)(n > 0 ? n : 1), sizeof(double)); }

Instance *instance_new(const char *api, const char *name, const char *token,
                       const char *resources, int logging_on, LogFunction log, void *env,
                       void (*logger)(void)) {
    const ModelDesc *m = &MODEL;
    Instance probe, *inst;
    memset(&probe, 0, sizeof probe);
    probe.m = m;
    probe.api = api;
    probe.name = (char *)(name ? name : "");
    probe.log = log;
    probe.env = env;
    probe.logger = logger;
    if (token == NULL || strcmp(token, m->token) != 0) {
        inst_log(&probe, ST_ERROR, "%s: wrong %s %s: this FMU (%s) is %s; instantiate it with the "
                 "one of its modelDescription.xml", m->name,
                 strcmp(api, "fmi2") == 0 ? "GUID" : "instantiation token",
                 token ? token : "(none)", m->name, m->token);
        return NULL;
    }
    inst = calloc(1, sizeof *inst);
    if (inst == NULL) return NULL;
    *inst = probe;
    inst->name = copy_text(name);
    inst->resources = resources ? copy_text(resources) : NULL;
    inst->logging_on = logging_on;
    inst->p = doubles(m->np);
    inst->u = doubles(m->nu);
    inst->y = doubles(m->ny);
    inst->x = doubles(m->nx);
    inst->text = calloc((size_t)(m->ntext > 0 ? m->ntext : 1), sizeof(char *));
    if (!inst->name || !inst->p || !inst->u || !inst->y || !inst->x || !inst->text) {
        inst_log(&probe, ST_FATAL, "%s: out of memory", m->name);
        instance_free(inst);
        return NULL;
    }
    set_start_values(inst);
    return inst;
}

void instance_free(Instance *inst) {
    int i;
    if (inst == NULL) return;
    instance_drop_data(inst);
    if (inst->text)
        for (i = 0; i < inst->m->ntext; i++) free(inst->text[i]);
    free(inst->text);
    free(inst->p);
    free(inst->u);
    free(inst->y);
    free(inst->x);
    free(inst->resources);
    free(inst->name);
    free(inst);
}

int instance_allowed(Instance *inst, const char *function, unsigned modes) {
    if (inst == NULL) return 0;
    if (modes & IN(inst->mode)) return 1;
    inst_log(inst, ST_ERROR, "%s: %s%s is not allowed in %s", inst->m->name, inst->api, function,
             MODE_NAMES[inst->mode]);
    return 0;
}

/* The initial outputs from the current parameters (a table block: its table read). */
int instance_ensure_outputs(Instance *inst) {
    const ModelDesc *m = inst->m;
    char msg[512] = "";
    if (inst->outputs_ready) return ST_OK;
    if (m->load) {
        char path[4096];
        const char *table = inst->text[m->resource_text];
        if (table[0] == '\0')
            snprintf(path, sizeof path, "%s%s", inst->resources ? inst->resources : "",
                     m->resource_file);
        else
            snprintf(path, sizeof path, "%s", table);
        instance_drop_data(inst);
        inst->data = m->load(path, inst->p, msg, sizeof msg);
        if (inst->data == NULL) {
            inst_log(inst, ST_ERROR, "%s: invalid parameters: %s", m->name, msg);
            return ST_ERROR;
        }
        if (m->play)
            m->play(inst->data, 0.0, inst->y);
        else
            m->outputs(inst->data, inst->y);
    } else if (m->block->init(inst->p, inst->x, inst->y, msg, sizeof msg) != 0) {
        inst_log(inst, ST_ERROR, "%s: invalid parameters: %s", m->name, msg);
        return ST_ERROR;
    }
    inst->outputs_ready = 1;
    return ST_OK;
}

int instance_enter_init(Instance *inst, double start_time) {
    if (!instance_allowed(inst, "EnterInitializationMode", IN(MODE_INSTANTIATED))) return ST_ERROR;
    inst->time = start_time;
    inst->mode = MODE_INITIALIZATION;
    return ST_OK;
}

int instance_exit_init(Instance *inst) {
    if (!instance_allowed(inst, "ExitInitializationMode", IN(MODE_INITIALIZATION))) return ST_ERROR;
    inst->outputs_ready = 0; /* from the parameters as they are now */
    if (instance_ensure_outputs(inst) != ST_OK) {
        inst->mode = MODE_ERROR;
        return ST_ERROR;
    }
    inst->mode = MODE_STEP;
    return ST_OK;
}

int instance_terminate(Instance *inst) {
    if (!instance_allowed(inst, "Terminate", IN(MODE_STEP))) return ST_ERROR;
    inst->mode = MODE_TERMINATED;
    return ST_OK;
}

int instance_reset(Instance *inst) {
    if (!instance_allowed(inst, "Reset", IN(MODE_INSTANTIATED) | IN(MODE_INITIALIZATION) |
                          IN(MODE_STEP) | IN(MODE_TERMINATED) | IN(MODE_ERROR)))
        return ST_ERROR;
    set_start_values(inst);
    return ST_OK;
}

/* The step refused: the reason logged at status error, discard returned (the pythonfmu FMUs'
   behaviour, which their model description states). */
static int refuse(Instance *inst, const char *message) {
    inst_log(inst, ST_ERROR, "%s", message);
    return ST_DISCARD;
}

int instance_do_step(Instance *inst, double t, double h) {
    const ModelDesc *m = inst->m;
    char msg[768], a[32], b[32], c[32];
    int i;
    if (!instance_allowed(inst, "DoStep", IN(MODE_STEP))) return ST_ERROR;
    if (inst->failed) {
        snprintf(msg, sizeof msg, "%s: step at t = %s s refused: the instance stopped after an "
                 "earlier error (%s); instantiate it again", m->name, repr(t, a, sizeof a),
                 inst->failure);
        return refuse(inst, msg);
    }
    if (!(isfinite(h) && h > 0.0)) {
        snprintf(msg, sizeof msg, "%s: communication step size h = %s s refused at t = %s s: it "
                 "must be a positive finite number of seconds", m->name, repr(h, a, sizeof a),
                 repr(t, b, sizeof b));
        return refuse(inst, msg);
    }
    if (m->fixed_step) {
        double sp = inst->p[m->sample_period_index];
        if (fabs(h - sp) > STEP_TOLERANCE * sp) {
            snprintf(msg, sizeof msg, "%s: communication step size h = %s s refused at t = %s s: "
                     "this sampled controller runs only at its sample period %s s (parameter "
                     "'sample_period'); step with h = sample_period", m->name,
                     repr(h, a, sizeof a), repr(t, b, sizeof b), repr(sp, c, sizeof c));
            return refuse(inst, msg);
        }
    }
    for (i = 0; i < m->nu; i++) {
        if (!isfinite(inst->u[i])) {
            snprintf(msg, sizeof msg, "%s: input '%s' is %s at t = %s s: expected a finite "
                     "number in %s; the step was not taken", m->name, m->u_names[i],
                     repr(inst->u[i], a, sizeof a), repr(t, b, sizeof b), m->u_units[i]);
            return refuse(inst, msg);
        }
    }
    if (m->play) {
        if (!isfinite(t)) {
            snprintf(msg, sizeof msg, "%s: time 't' must be a finite number of seconds, got %s",
                     m->name, repr(t, a, sizeof a));
            return refuse(inst, msg);
        }
        m->play(inst->data, t, inst->y);
    } else if (m->step) {
        m->step(inst->data, inst->u, h, inst->y); /* a table block with memory: no failure */
    } else {
        char why[512];
        why[0] = '\0'; /* not the whole buffer: this is every step */
        if (m->block->step(inst->p, inst->x, inst->u, inst->y, t, h, why, sizeof why) != 0) {
            inst->failed = 1;
            snprintf(inst->failure, sizeof inst->failure, "%s", why);
            snprintf(msg, sizeof msg, "%s: step at t = %s s failed: %s", m->name,
                     repr(t, a, sizeof a), why);
            return refuse(inst, msg);
        }
    }
    inst->time = t + h;
    return ST_OK;
}

/* ---- variables ------------------------------------------------------------------------ */

static const char *const TYPE_NAMES[] = {"Real (Float64)", "Integer (Int32)", "Boolean", "String"};

static const VarRef *variable(Instance *inst, unsigned vr, int type, const char *function) {
    const VarRef *v;
    if (vr >= (unsigned)inst->m->nvars) {
        inst_log(inst, ST_ERROR, "%s: %s%s: no variable has value reference %u (the FMU has 0 to "
                 "%d)", inst->m->name, inst->api, function, vr, inst->m->nvars - 1);
        return NULL;
    }
    v = &inst->m->vars[vr];
    if (v->type != type) {
        inst_log(inst, ST_ERROR, "%s: %s%s: variable '%s' (value reference %u) is of type %s, "
                 "not %s", inst->m->name, inst->api, function, v->name, vr, TYPE_NAMES[v->type],
                 TYPE_NAMES[type]);
        return NULL;
    }
    return v;
}

int instance_get_real(Instance *inst, const unsigned *vr, size_t n, double *value, int type) {
    size_t k;
    const unsigned readable = IN(MODE_INITIALIZATION) | IN(MODE_STEP) | IN(MODE_TERMINATED) |
                              IN(MODE_ERROR);
    if (!instance_allowed(inst, "Get", readable)) return ST_ERROR;
    for (k = 0; k < n; k++) {
        const VarRef *v = variable(inst, vr[k], type, "Get");
        if (v == NULL) return ST_ERROR;
        switch (v->kind) {
        case VK_INPUT: value[k] = inst->u[v->index]; break;
        case VK_OUTPUT:
            if (inst->mode == MODE_INITIALIZATION && instance_ensure_outputs(inst) != ST_OK) return ST_ERROR;
            value[k] = inst->y[v->index];
            break;
        case VK_PARAM: value[k] = inst->p[v->index]; break;
        case VK_TIME: value[k] = inst->time; break;
        default: return ST_ERROR;
        }
    }
    return ST_OK;
}

/* Whether value v is in parameter slot i's range; else the message says the range. */
static int check_range(Instance *inst, int i, double v, const char *name) {
    const ModelDesc *m = inst->m;
    char a[32], lo[32], hi[32];
    int kind = m->p_kind[i];
    int open = m->p_min_open[i];
    int ok = isfinite(v) && (open ? v > m->p_min[i] : v >= m->p_min[i]) && v <= m->p_max[i];
    if (ok && kind != PK_REAL) ok = v == floor(v);
    if (ok) return 1;
    snprintf(lo, sizeof lo, "%s", m->p_min[i] <= -1e308 ? "-inf" : repr(m->p_min[i], a, sizeof a));
    snprintf(hi, sizeof hi, "%s", m->p_max[i] >= 1e308 ? "inf" : repr(m->p_max[i], a, sizeof a));
    inst_log(inst, ST_ERROR, "%s: parameter '%s' must be %sin %s%s, %s%s, got %s; the value was not "
             "set", m->name, name, kind == PK_INTEGER ? "a whole number " : "",
             open ? "(" : "[", lo, hi, m->p_max[i] >= 1e308 ? ")" : "]", repr(v, a, sizeof a));
    return 0;
}

/* A parameter may be set before exitInitializationMode only (variability fixed). */
static int parameter_settable(Instance *inst, const char *name) {
    if (inst->mode == MODE_INSTANTIATED || inst->mode == MODE_INITIALIZATION) return 1;
    inst_log(inst, ST_ERROR, "%s: parameter '%s' has variability 'fixed': set it before "
             "%sExitInitializationMode", inst->m->name, name, inst->api);
    return 0;
}

int instance_set_real(Instance *inst, const unsigned *vr, size_t n, const double *value, int type) {
    size_t k;
    if (!instance_allowed(inst, "Set", IN(MODE_INSTANTIATED) | IN(MODE_INITIALIZATION) |
                          IN(MODE_STEP)))
        return ST_ERROR;
    for (k = 0; k < n; k++) {
        const VarRef *v = variable(inst, vr[k], type, "Set");
        if (v == NULL) return ST_ERROR;
        if (v->kind == VK_INPUT) {
            inst->u[v->index] = value[k]; /* a NaN is refused by the step, naming the input */
        } else if (v->kind == VK_PARAM) {
            if (!parameter_settable(inst, v->name)) return ST_ERROR;
            if (type == VT_BOOLEAN) {
                inst->p[v->index] = value[k] != 0.0 ? 1.0 : 0.0;
            } else {
                if (!check_range(inst, v->index, value[k], v->name)) return ST_ERROR;
                inst->p[v->index] = value[k];
            }
            instance_drop_data(inst);
        } else {
            inst_log(inst, ST_ERROR, "%s: variable '%s' is an %s: it cannot be set", inst->m->name,
                     v->name, v->kind == VK_OUTPUT ? "output" : "independent variable");
            return ST_ERROR;
        }
    }
    return ST_OK;
}

/* The index of `text` in the choice list of parameter slot i, or -1. */
static int choice_index(const char *const *list, const char *text) {
    int index;
    for (index = 0; list && list[index]; index++)
        if (strcmp(list[index], text) == 0) return index;
    return -1;
}

int instance_get_text(Instance *inst, const unsigned *vr, size_t n, const char **value) {
    size_t k;
    const unsigned readable = IN(MODE_INITIALIZATION) | IN(MODE_STEP) | IN(MODE_TERMINATED) |
                              IN(MODE_ERROR);
    if (!instance_allowed(inst, "GetString", readable)) return ST_ERROR;
    for (k = 0; k < n; k++) {
        const VarRef *v = variable(inst, vr[k], VT_STRING, "GetString");
        if (v == NULL) return ST_ERROR;
        if (v->kind == VK_TEXT)
            value[k] = inst->text[v->index]; /* valid until it is set again or freed */
        else
            value[k] = inst->m->p_choice_lists[v->index][(int)inst->p[v->index]];
    }
    return ST_OK;
}

int instance_set_text(Instance *inst, const unsigned *vr, size_t n, const char *const *value) {
    size_t k;
    if (!instance_allowed(inst, "SetString", IN(MODE_INSTANTIATED) | IN(MODE_INITIALIZATION)))
        return ST_ERROR;
    for (k = 0; k < n; k++) {
        const VarRef *v = variable(inst, vr[k], VT_STRING, "SetString");
        const char *text = value[k] ? value[k] : "";
        if (v == NULL) return ST_ERROR;
        if (v->kind == VK_TEXT) {
            char *copy = copy_text(text);
            if (copy == NULL) return ST_FATAL;
            free(inst->text[v->index]);
            inst->text[v->index] = copy;
        } else {
            const char *choices = inst->m->p_choices[v->index];
            const char *const *list = inst->m->p_choice_lists[v->index];
            int index = choice_index(list, text);
            if (index < 0) {
                inst_log(inst, ST_ERROR, "%s: parameter '%s' must be one of [%s], got '%s'; the "
                         "value was not set (it is still '%s')", inst->m->name, v->name, choices,
                         text, list[(int)inst->p[v->index]]);
                return ST_ERROR;
            }
            inst->p[v->index] = (double)index;
        }
        instance_drop_data(inst);
    }
    return ST_OK;
}
