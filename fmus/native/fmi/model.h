/* The shared FMI layer of the native FMUs: one model (a BlockInfo of the native core, or the
 * reference player) and the FMI semantics every host relies on, independent of the FMI
 * version.  fmi2.c and fmi3.c are thin entry points over the functions declared here.
 *
 * Per FMU the build (fmus/native/build.py) writes config.h (the model identifier and the
 * instantiation token) and model.c (the one `const ModelDesc MODEL` of the FMU: its variable
 * table by value reference, from the model description and the block's layout header
 * <Block>_layout.h of fmus/native/layout.py).  The Reference-FMUs pattern: one shared layer,
 * a small generated description per model.
 *
 * Statuses are the FMI numbers (ok 0, warning 1, discard 2, error 3, fatal 4), the same in
 * FMI 2.0 and FMI 3.0.
 */
#ifndef CONTOURING_FMI_MODEL_H
#define CONTOURING_FMI_MODEL_H

#include <stddef.h>

#include "block.h"

enum { ST_OK = 0, ST_WARNING = 1, ST_DISCARD = 2, ST_ERROR = 3, ST_FATAL = 4 };

/* What a value reference names. */
enum { VK_INPUT, VK_OUTPUT, VK_PARAM, VK_TEXT, VK_TIME };
/* The FMI type of a variable (its element in the model description). */
enum { VT_REAL, VT_INTEGER, VT_BOOLEAN, VT_STRING };
/* The kind of a parameter slot in p (the layout header's CORE_KIND_*). */
enum { PK_REAL, PK_INTEGER, PK_BOOLEAN, PK_CHOICE };

typedef struct VarRef {
    const char *name;
    int kind;  /* VK_* */
    int type;  /* VT_* */
    int index; /* into u, y, p or the texts */
} VarRef;

typedef struct ModelDesc {
    const char *name;  /* the catalogue name and model identifier */
    const char *token; /* GUID / instantiation token */
    const BlockInfo *block; /* the law; NULL for the player (load/play below) */
    int np, nu, ny, nx, ntext;
    const char *const *p_names;
    const char *const *p_units;
    const double *p_default; /* the catalogue's (the layout header's); p_start: this FMU's */
    const int *p_kind;
    const double *p_start, *p_min, *p_max;
    const int *p_min_open;
    const char *const *p_choices; /* "a,b,c" for a CHOICE slot, else NULL */
    const char *const *const *p_choice_lists; /* the same as NULL-terminated lists */
    const char *const *u_names;
    const char *const *u_units;
    const double *u_start;
    const char *const *y_names;
    const char *const *y_units;
    const char *const *x_names; /* the block's memory, for messages and the docs */
    const char *const *x_units;
    const char *const *text_names;
    const char *const *text_start;
    int nvars;
    const VarRef *vars; /* by value reference 0 .. nvars-1 */
    int fixed_step;     /* h must equal p[sample_period_index] */
    int sample_period_index;
    /* a block that plays a table (block NULL): the table is read at initialization
       (resource_file in resources/ when the text parameter resource_text is empty) into the
       block's data, which unload frees */
    const char *resource_file;
    int resource_text;
    void *(*load)(const char *path, const double *p, char *msg, size_t msglen);
    void (*unload)(void *data);
    /* the player (player.c): stateless, the outputs of a step at t */
    void (*play)(const void *data, double t, double *y);
    /* a table block with memory (RepetitiveControl, repetitive.c; play NULL): the outputs
       before the first step, a step on the inputs u, and the memory a step changes, which an
       FMU state copies (memory_size bytes, fixed from load to unload) */
    void (*outputs)(const void *data, double *y);
    void (*step)(void *data, const double *u, double h, double *y);
    size_t (*memory_size)(const void *data);
    void (*save)(const void *data, void *into);
    void (*restore)(void *data, const void *from);
} ModelDesc;

extern const ModelDesc MODEL;

/* The life of an instance (FMI 2.0 and 3.0 co-simulation alike). */
typedef enum {
    MODE_INSTANTIATED, MODE_INITIALIZATION, MODE_STEP, MODE_TERMINATED, MODE_ERROR
} Mode;

struct Instance;
typedef void (*LogFunction)(struct Instance *inst, int status, const char *category,
                            const char *message);

typedef struct Instance {
    const ModelDesc *m;
    char *name;
    char *resources; /* the resources folder, ending in '/' (may be NULL) */
    const char *api; /* "fmi2" or "fmi3": names the FMI functions in messages */
    LogFunction log;
    void *env;     /* the host's instance environment */
    void (*logger)(void); /* the host's callback (FMI 2 or 3 type, cast by the entry points) */
    int logging_on;
    Mode mode;
    double time;
    int outputs_ready; /* y holds the initial outputs of the current parameters */
    int failed;        /* an error inside the model stopped the instance */
    char failure[256]; /* what it was */
    double *p, *u, *y, *x;
    char **text;
    void *data; /* a table block's table (and memory) */
} Instance;

/* A copy of what a step changes: x, y, u, the time, the mode and the failure flag, and a
   table block's memory (its memory_size bytes after the values; 0 before it is loaded). */
typedef struct Snapshot {
    size_t bytes;  /* the whole snapshot */
    size_t memory; /* the table block's memory */
    double time;
    int mode, failed, outputs_ready;
    double values[1]; /* u, y, x (nu + ny + nx, at least one), then the memory */
} Snapshot;

Instance *instance_new(const char *api, const char *name, const char *token,
                       const char *resources, int logging_on, LogFunction log, void *env,
                       void (*logger)(void));
void instance_free(Instance *inst);
void inst_log(Instance *inst, int status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
int instance_allowed(Instance *inst, const char *function, unsigned modes);
#define IN(mode) (1u << (mode))

int instance_enter_init(Instance *inst, double start_time);
int instance_exit_init(Instance *inst);
int instance_terminate(Instance *inst);
int instance_reset(Instance *inst);
int instance_do_step(Instance *inst, double t, double h);

int instance_get_real(Instance *inst, const unsigned *vr, size_t n, double *value, int type);
int instance_set_real(Instance *inst, const unsigned *vr, size_t n, const double *value, int type);
int instance_get_text(Instance *inst, const unsigned *vr, size_t n, const char **value);
int instance_set_text(Instance *inst, const unsigned *vr, size_t n, const char *const *value);

/* The layer's own, for state.c: the table block's data freed; the initial outputs of the
   current parameters made (a table block: its table read), ST_OK or ST_ERROR logged. */
void instance_drop_data(Instance *inst);
int instance_ensure_outputs(Instance *inst);

Snapshot *instance_snapshot(Instance *inst, Snapshot *into);
int instance_restore(Instance *inst, const Snapshot *s);
size_t instance_snapshot_size(const Instance *inst);
/* A copy of the serialized FMU state `bytes` (checked to be one of this model's), or NULL
   with the reason logged; `function` names the caller in the message. */
Snapshot *instance_snapshot_copy(Instance *inst, const char *function, const void *bytes,
                                 size_t size);

/* The FMU-state calls of both APIs over one Snapshot (state.c): `function` is the call's name
   without its API prefix (for the log); ST_OK or ST_ERROR (logged where an instance is). */
int state_get(Instance *inst, const char *function, void **state);
int state_set(Instance *inst, const char *function, const void *state);
int state_free(Instance *inst, void **state);
int state_size(Instance *inst, const void *state, size_t *size);
int state_serialize(Instance *inst, const char *function, const void *state, void *bytes,
                    size_t size);
int state_deserialize(Instance *inst, const char *function, const void *bytes, size_t size,
                      void **state);

#endif
