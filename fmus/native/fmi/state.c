/* The FMU state of a native FMU (model.h's Snapshot), shared by the FMI 2.0 and FMI 3.0 entry
 * points: the block's memory x with the inputs, outputs, time, mode and failure flag, and a
 * table block's memory (its step counter and lap memory: ModelDesc.memory_size, save,
 * restore) after them; get/set, copy and serialize read and write it whole. */
#include "model.h"

#include <stddef.h>
#include <stdlib.h>
#include <string.h>

static size_t values_end(const ModelDesc *m) {
    int n = m->nu + m->ny + m->nx;
    return offsetof(Snapshot, values) + (size_t)(n > 1 ? n : 1) * sizeof(double);
}

/* The memory of a table block with memory, 0 bytes before it is loaded. */
static size_t memory_size(const Instance *inst) {
    return inst->data && inst->m->memory_size ? inst->m->memory_size(inst->data) : 0;
}

size_t instance_snapshot_size(const Instance *inst) {
    return values_end(inst->m) + memory_size(inst);
}

Snapshot *instance_snapshot(Instance *inst, Snapshot *into) {
    const ModelDesc *m = inst->m;
    size_t size = instance_snapshot_size(inst);
    Snapshot *s = into;
    if (s != NULL && s->bytes != size) { /* the memory was loaded since: a new one */
        free(s);
        s = NULL;
    }
    if (s == NULL) s = malloc(size);
    if (s == NULL) {
        inst_log(inst, ST_ERROR, "%s: out of memory for an FMU state", m->name);
        return NULL;
    }
    s->bytes = size;
    s->memory = memory_size(inst);
    s->time = inst->time;
    s->mode = (int)inst->mode;
    s->failed = inst->failed;
    s->outputs_ready = inst->outputs_ready;
    memcpy(s->values, inst->u, (size_t)m->nu * sizeof(double));
    memcpy(s->values + m->nu, inst->y, (size_t)m->ny * sizeof(double));
    memcpy(s->values + m->nu + m->ny, inst->x, (size_t)m->nx * sizeof(double));
    if (s->memory) m->save(inst->data, (char *)s + values_end(m));
    return s;
}

/* Whether s is a snapshot of this model (its sizes; its memory's size checked at restore). */
static int snapshot_fits(const ModelDesc *m, const Snapshot *s, size_t size) {
    return size >= values_end(m) && s->bytes == size && s->memory == size - values_end(m) &&
           (s->memory == 0 || m->memory_size != NULL) &&
           (s->mode == MODE_STEP || s->mode == MODE_TERMINATED || s->mode == MODE_INITIALIZATION);
}

Snapshot *instance_snapshot_copy(Instance *inst, const char *function, const void *bytes,
                                 size_t size) {
    Snapshot *s;
    if (bytes == NULL || size < values_end(inst->m) ||
        !snapshot_fits(inst->m, (const Snapshot *)bytes, size)) {
        inst_log(inst, ST_ERROR, "%s: %s%s: %lu bytes are not an FMU state of this model",
                 inst->m->name, inst->api, function, (unsigned long)size);
        return NULL;
    }
    s = malloc(size);
    if (s == NULL) {
        inst_log(inst, ST_ERROR, "%s: out of memory for an FMU state", inst->m->name);
        return NULL;
    }
    memcpy(s, bytes, size);
    return s;
}

int instance_restore(Instance *inst, const Snapshot *s) {
    const ModelDesc *m = inst->m;
    if (!snapshot_fits(m, s, s->bytes)) {
        inst_log(inst, ST_ERROR, "%s: the FMU state to restore is not one of this model's",
                 m->name);
        return ST_ERROR;
    }
    if (m->memory_size && s->memory == 0) {
        instance_drop_data(inst); /* taken before the memory was loaded: loaded afresh when needed */
    } else if (m->load && inst->data == NULL && instance_ensure_outputs(inst) != ST_OK) {
        return ST_ERROR;
    }
    if (s->memory != memory_size(inst)) {
        inst_log(inst, ST_ERROR, "%s: the FMU state to restore holds a lap memory of %lu bytes, "
                 "this instance's is %lu bytes (other parameters)", m->name,
                 (unsigned long)s->memory, (unsigned long)memory_size(inst));
        return ST_ERROR;
    }
    inst->time = s->time;
    inst->mode = (Mode)s->mode;
    inst->failed = s->failed;
    inst->outputs_ready = inst->data != NULL ? 1 : s->outputs_ready && m->load == NULL;
    memcpy(inst->u, s->values, (size_t)m->nu * sizeof(double));
    memcpy(inst->y, s->values + m->nu, (size_t)m->ny * sizeof(double));
    memcpy(inst->x, s->values + m->nu + m->ny, (size_t)m->nx * sizeof(double));
    if (s->memory) m->restore(inst->data, (const char *)s + values_end(m));
    return ST_OK;
}

/* ---- the FMU-state calls of both APIs (fmi2/fmi3 Get/Set/Free/Serialize...FMUstate) ------ */

#define STATE_MODES (IN(MODE_INITIALIZATION) | IN(MODE_STEP) | IN(MODE_TERMINATED))

int state_get(Instance *inst, const char *function, void **state) {
    Snapshot *s;
    if (state == NULL || !instance_allowed(inst, function, STATE_MODES)) return ST_ERROR;
    s = instance_snapshot(inst, (Snapshot *)*state);
    if (s == NULL) return ST_ERROR;
    *state = s;
    return ST_OK;
}

int state_set(Instance *inst, const char *function, const void *state) {
    if (state == NULL || !instance_allowed(inst, function, STATE_MODES)) return ST_ERROR;
    return instance_restore(inst, (const Snapshot *)state);
}

int state_free(Instance *inst, void **state) {
    if (inst == NULL || state == NULL) return ST_ERROR;
    free(*state);
    *state = NULL;
    return ST_OK;
}

int state_size(Instance *inst, const void *state, size_t *size) {
    if (inst == NULL || state == NULL || size == NULL) return ST_ERROR;
    *size = ((const Snapshot *)state)->bytes;
    return ST_OK;
}

int state_serialize(Instance *inst, const char *function, const void *state, void *bytes,
                    size_t size) {
    if (inst == NULL) return ST_ERROR;
    if (state == NULL || bytes == NULL || size != ((const Snapshot *)state)->bytes) {
        inst_log(inst, ST_ERROR, "%s: %s%s needs %lu bytes", inst->m->name, inst->api, function,
                 state ? (unsigned long)((const Snapshot *)state)->bytes : 0ul);
        return ST_ERROR;
    }
    memcpy(bytes, state, size);
    return ST_OK;
}

int state_deserialize(Instance *inst, const char *function, const void *bytes, size_t size,
                      void **state) {
    Snapshot *s;
    if (inst == NULL || state == NULL) return ST_ERROR;
    s = instance_snapshot_copy(inst, function, bytes, size);
    if (s == NULL) return ST_ERROR;
    *state = s;
    return ST_OK;
}
