/* fwd.drivers.hid._framereader: the HID decoder's hot path, compiled (optional).
 *
 * One FrameReader per contact report layout does what HidDecoder.feed, _read_slots,
 * _sync, _emit and Timebase.frame_time do for a report of that layout: read the header
 * and every slot, apply the hid-multitouch quirks, keep the live contacts, assemble and
 * emit frames. The pure-Python decoder is the reference; tests compare the two on every
 * corpus recording and on random reports. Nothing here parses descriptors or decides
 * policy: fastpath.py compiles the layout into the spec this type is built from.
 *
 * State stays in the decoder's Python objects (slots dataclasses), which this code reads
 * and writes in place through their member offsets, so both implementations share it and
 * anything rare (device silence, contacts missing from a frame, short or foreign reports)
 * is handed back to Python callables.
 */
#include "../_slotspec.h"
#include <math.h>
#include <stdint.h>

enum { F_TIP, F_IN_RANGE, F_CONFIDENCE, F_BUTTON, F_CONTACT_ID, F_X, F_Y, F_PRESSURE, F_WIDTH, F_HEIGHT, F_AZIMUTH, N_FIELDS };
enum { RULE_KEY, RULE_CONTACTNUMBER, RULE_CONTACTID_MINUS_ONE, RULE_CYPRESS, RULE_CONTACTID };
enum { MODE_FINGER, MODE_PEN, MODE_MOUSE };
enum { C_ID, C_T, C_X, C_Y, C_MAJOR, C_MINOR, C_ANGLE, C_PRESSURE, C_CONFIDENCE, C_KIND, N_CONTACT };

static const char *FIELD_NAMES[N_FIELDS] = {
    "tip", "in_range", "confidence", "button", "contact_id", "x", "y", "pressure", "width", "height", "azimuth"};
static const char *CONTACT_NAMES[N_CONTACT] = {
    "id", "t", "x", "y", "major", "minor", "angle", "pressure", "confidence", "kind"};

typedef struct {
    int present;
    int bit;   /* in the payload, after the report id byte */
    int size;  /* 0..32 */
    int is_signed;
} Field;

typedef struct {
    Field f[N_FIELDS];
    double w_scale, h_scale, p_min, p_inv, az_min, az_scale;
} Slot;

typedef struct FrameReader {
    PyObject_HEAD
    /* the layout */
    int rid, uses_ids;
    Py_ssize_t id_bytes, need;
    int nslots;
    Slot *slots;
    Field scan, count;
    long long scan_modulus;
    int limited, mode, slot_rule, id_as_key, check_valid, valid_inrange, nsmu, valid_confidence;
    int ignore_duplicates, win8_ptp;
    double x_min, sx, width_mm, y_min, sy, height_mm;
    double silence, resync_after, max_drift, max_max_contacts;
    /* the decoder's objects */
    PyObject *kind, *device_id, *live, *seen_at, *missed, *seen, *nan;
    PyObject *state, *stats, *frame_state, *timebase;
    PyObject *expire, *settle, *fallback;
    PyTypeObject *contact_type, *frame_type;
    struct FrameReader *routes[256];  /* by report id, for feed() */
    /* member offsets */
    Py_ssize_t c_off[N_CONTACT], fr_t, fr_device, fr_contacts;
    Py_ssize_t st_next_id, st_last_host, st_nonempty, st_max_contacts;
    Py_ssize_t ss_reports, ss_frames, ss_duplicates, ss_continued;
    Py_ssize_t fs_expected, fs_received, fs_prev_scan, fs_frame_t;
    Py_ssize_t tb_unit, tb_last_t, tb_last_host, tb_last_scan, tb_resyncs;
} FrameReader;

/* ---- slots of Python objects, by offset ------------------------------------------- */

static int get_long(PyObject *obj, Py_ssize_t off, const char *name, long long *out)
{
    PyObject *v = need_slot(obj, off, name);
    if (v == NULL)
        return -1;
    *out = PyLong_AsLongLong(v);
    return (*out == -1 && PyErr_Occurred()) ? -1 : 0;
}

static int put_long(PyObject *obj, Py_ssize_t off, long long value)
{
    PyObject *v = PyLong_FromLongLong(value);
    if (v == NULL)
        return -1;
    put(obj, off, v);
    return 0;
}

static int add_long(PyObject *obj, Py_ssize_t off, const char *name, long long delta)
{
    long long v;
    if (get_long(obj, off, name, &v) < 0)
        return -1;
    return put_long(obj, off, v + delta);
}

static int put_double(PyObject *obj, Py_ssize_t off, double value)
{
    PyObject *v = PyFloat_FromDouble(value);
    if (v == NULL)
        return -1;
    put(obj, off, v);
    return 0;
}

/* ---- report bits ------------------------------------------------------------------ */

/* A value as hid-core reads it: little-endian bits, sign-extended when signed. */
static inline long long read_field(const uint8_t *payload, const Field *f)
{
    if (f->size == 0)
        return 0;
    int first = f->bit >> 3, shift = f->bit & 7;
    int nbytes = (shift + f->size + 7) >> 3;
    uint64_t v = 0;
    for (int i = 0; i < nbytes; i++)
        v |= (uint64_t)payload[first + i] << (8 * i);
    v = (v >> shift) & ((f->size == 64) ? ~0ULL : ((1ULL << f->size) - 1));
    if (f->is_signed && (v >> (f->size - 1)) & 1)
        return (long long)v - (long long)(1ULL << f->size);
    return (long long)v;
}

/* Python's float modulo: the result has the sign of the divisor. */
static inline double py_fmod(double x, double y)
{
    double m = fmod(x, y);
    if (m) {
        if ((y < 0) != (m < 0))
            m += y;
    } else {
        m = copysign(0.0, y);
    }
    return m;
}

/* ---- construction ----------------------------------------------------------------- */

static int parse_field(PyObject *spec, Field *out, Py_ssize_t payload_bits)
{
    memset(out, 0, sizeof(*out));
    if (spec == Py_None)
        return 0;
    if (!PyArg_ParseTuple(spec, "iii", &out->bit, &out->size, &out->is_signed))
        return -1;
    if (out->bit < 0 || out->size < 0 || out->size > 32 || out->bit + out->size > payload_bits) {
        PyErr_SetString(PyExc_ValueError, "frame reader: a field lies outside its report or exceeds 32 bits");
        return -1;
    }
    out->present = 1;
    return 0;
}

static int int_item(PyObject *spec, const char *key, int *out)
{
    PyObject *v = item(spec, key);
    if (v == NULL)
        return -1;
    long x = PyLong_AsLong(v);
    if (x == -1 && PyErr_Occurred())
        return -1;
    *out = (int)x;
    return 0;
}

static int parse_slots(FrameReader *self, PyObject *list, Py_ssize_t payload_bits)
{
    if (!PyList_Check(list) || PyList_GET_SIZE(list) == 0 || PyList_GET_SIZE(list) > 256) {
        PyErr_SetString(PyExc_ValueError, "frame reader: slots must be a list of 1 to 256 slots");
        return -1;
    }
    self->nslots = (int)PyList_GET_SIZE(list);
    self->slots = PyMem_Calloc(self->nslots, sizeof(Slot));
    if (self->slots == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    for (int k = 0; k < self->nslots; k++) {
        PyObject *fields, *scales;
        Slot *slot = &self->slots[k];
        if (!PyArg_ParseTuple(PyList_GET_ITEM(list, k), "OO", &fields, &scales))
            return -1;
        if (!PyDict_Check(fields)) {
            PyErr_SetString(PyExc_TypeError, "frame reader: a slot's fields must be a dict");
            return -1;
        }
        for (int j = 0; j < N_FIELDS; j++) {
            PyObject *f = PyDict_GetItemString(fields, FIELD_NAMES[j]);
            if (parse_field(f ? f : Py_None, &slot->f[j], payload_bits) < 0)
                return -1;
        }
        if (!slot->f[F_X].present || !slot->f[F_Y].present) {
            PyErr_SetString(PyExc_ValueError, "frame reader: every slot needs X and Y");
            return -1;
        }
        if (!PyArg_ParseTuple(scales, "dddddd", &slot->w_scale, &slot->h_scale, &slot->p_min, &slot->p_inv,
                              &slot->az_min, &slot->az_scale))
            return -1;
    }
    return 0;
}

static int resolve_offsets(FrameReader *self)
{
    for (int j = 0; j < N_CONTACT; j++)
        if ((self->c_off[j] = type_member_offset(self->contact_type, CONTACT_NAMES[j])) < 0)
            return -1;
    if ((self->fr_t = type_member_offset(self->frame_type, "t")) < 0 ||
        (self->fr_device = type_member_offset(self->frame_type, "device")) < 0 ||
        (self->fr_contacts = type_member_offset(self->frame_type, "contacts")) < 0 ||
        (self->st_next_id = member_offset(self->state, "next_id")) < 0 ||
        (self->st_last_host = member_offset(self->state, "last_report_host")) < 0 ||
        (self->st_nonempty = member_offset(self->state, "last_frame_nonempty")) < 0 ||
        (self->st_max_contacts = member_offset(self->state, "max_contacts")) < 0 ||
        (self->ss_reports = member_offset(self->stats, "reports")) < 0 ||
        (self->ss_frames = member_offset(self->stats, "frames")) < 0 ||
        (self->ss_duplicates = member_offset(self->stats, "duplicates")) < 0 ||
        (self->ss_continued = member_offset(self->stats, "continued_frames")) < 0 ||
        (self->fs_expected = member_offset(self->frame_state, "expected")) < 0 ||
        (self->fs_received = member_offset(self->frame_state, "received")) < 0 ||
        (self->fs_prev_scan = member_offset(self->frame_state, "prev_scan")) < 0 ||
        (self->fs_frame_t = member_offset(self->frame_state, "frame_t")) < 0 ||
        (self->tb_unit = member_offset(self->timebase, "unit_s")) < 0 ||
        (self->tb_last_t = member_offset(self->timebase, "last_t")) < 0 ||
        (self->tb_last_host = member_offset(self->timebase, "last_host")) < 0 ||
        (self->tb_last_scan = member_offset(self->timebase, "last_scan")) < 0 ||
        (self->tb_resyncs = member_offset(self->timebase, "resyncs")) < 0)
        return -1;
    return 0;
}

static int FrameReader_init(FrameReader *self, PyObject *args, PyObject *kwds)
{
    PyObject *spec, *contact_type, *frame_type;
    int payload_bytes;
    if (!PyArg_ParseTuple(args, "O!:FrameReader", &PyDict_Type, &spec))
        return -1;
    if (self->slots != NULL || self->live != NULL) {
        PyErr_SetString(PyExc_RuntimeError, "frame reader: already initialised");
        return -1;
    }
    if (int_item(spec, "rid", &self->rid) < 0 || int_item(spec, "uses_ids", &self->uses_ids) < 0 ||
        int_item(spec, "payload_bytes", &payload_bytes) < 0 || int_item(spec, "limited", &self->limited) < 0 ||
        int_item(spec, "mode", &self->mode) < 0 || int_item(spec, "slot_rule", &self->slot_rule) < 0 ||
        int_item(spec, "id_as_key", &self->id_as_key) < 0 || int_item(spec, "check_valid", &self->check_valid) < 0 ||
        int_item(spec, "valid_inrange", &self->valid_inrange) < 0 || int_item(spec, "nsmu", &self->nsmu) < 0 ||
        int_item(spec, "valid_confidence", &self->valid_confidence) < 0 ||
        int_item(spec, "ignore_duplicates", &self->ignore_duplicates) < 0 ||
        int_item(spec, "win8_ptp", &self->win8_ptp) < 0)
        return -1;
    if (self->rid < 0 || self->rid > 255 || payload_bytes < 0) {
        PyErr_SetString(PyExc_ValueError, "frame reader: bad report id or size");
        return -1;
    }
    self->id_bytes = self->uses_ids ? 1 : 0;
    self->need = payload_bytes + self->id_bytes;
    Py_ssize_t payload_bits = (Py_ssize_t)payload_bytes * 8;
    PyObject *scan = item(spec, "scan"), *count = item(spec, "count"), *modulus = item(spec, "scan_modulus");
    if (scan == NULL || count == NULL || modulus == NULL || parse_field(scan, &self->scan, payload_bits) < 0 ||
        parse_field(count, &self->count, payload_bits) < 0)
        return -1;
    self->scan_modulus = PyLong_AsLongLong(modulus);
    if (self->scan_modulus == -1 && PyErr_Occurred())
        return -1;
    PyObject *linear = item(spec, "linear");
    if (linear == NULL || !PyArg_ParseTuple(linear, "dddddd", &self->x_min, &self->sx, &self->width_mm, &self->y_min,
                                            &self->sy, &self->height_mm))
        return -1;
    if (double_item(spec, "silence", &self->silence) < 0 || double_item(spec, "resync_after", &self->resync_after) < 0 ||
        double_item(spec, "max_drift", &self->max_drift) < 0 ||
        double_item(spec, "max_max_contacts", &self->max_max_contacts) < 0)
        return -1;
    PyObject *slots = item(spec, "slots");
    if (slots == NULL || parse_slots(self, slots, payload_bits) < 0)
        return -1;
    if (object_item(spec, "kind", &self->kind) < 0 || object_item(spec, "device_id", &self->device_id) < 0 ||
        object_item(spec, "live", &self->live) < 0 || object_item(spec, "seen_at", &self->seen_at) < 0 ||
        object_item(spec, "missed", &self->missed) < 0 || object_item(spec, "seen", &self->seen) < 0 ||
        object_item(spec, "state", &self->state) < 0 || object_item(spec, "stats", &self->stats) < 0 ||
        object_item(spec, "frame_state", &self->frame_state) < 0 || object_item(spec, "timebase", &self->timebase) < 0 ||
        object_item(spec, "expire", &self->expire) < 0 || object_item(spec, "settle", &self->settle) < 0 ||
        object_item(spec, "fallback", &self->fallback) < 0)
        return -1;
    if (!PyDict_CheckExact(self->live) || !PyDict_CheckExact(self->seen_at) || !PyDict_CheckExact(self->missed) ||
        !PySet_CheckExact(self->seen)) {
        PyErr_SetString(PyExc_TypeError, "frame reader: live, seen_at, missed must be dicts and seen a set");
        return -1;
    }
    if ((contact_type = item(spec, "contact_type")) == NULL || (frame_type = item(spec, "frame_type")) == NULL)
        return -1;
    if (!PyType_Check(contact_type) || !PyType_Check(frame_type)) {
        PyErr_SetString(PyExc_TypeError, "frame reader: contact_type and frame_type must be types");
        return -1;
    }
    Py_INCREF(contact_type);
    Py_INCREF(frame_type);
    self->contact_type = (PyTypeObject *)contact_type;
    self->frame_type = (PyTypeObject *)frame_type;
    self->nan = PyFloat_FromDouble(Py_NAN);
    if (self->nan == NULL)
        return -1;
    return resolve_offsets(self);
}

static int FrameReader_traverse(FrameReader *self, visitproc visit, void *arg)
{
    Py_VISIT(self->kind);
    Py_VISIT(self->device_id);
    Py_VISIT(self->live);
    Py_VISIT(self->seen_at);
    Py_VISIT(self->missed);
    Py_VISIT(self->seen);
    Py_VISIT(self->state);
    Py_VISIT(self->stats);
    Py_VISIT(self->frame_state);
    Py_VISIT(self->timebase);
    Py_VISIT(self->expire);
    Py_VISIT(self->settle);
    Py_VISIT(self->fallback);
    Py_VISIT(self->contact_type);
    Py_VISIT(self->frame_type);
    for (int i = 0; i < 256; i++)
        Py_VISIT(self->routes[i]);
    return 0;
}

static int FrameReader_clear(FrameReader *self)
{
    Py_CLEAR(self->kind);
    Py_CLEAR(self->device_id);
    Py_CLEAR(self->live);
    Py_CLEAR(self->seen_at);
    Py_CLEAR(self->missed);
    Py_CLEAR(self->seen);
    Py_CLEAR(self->state);
    Py_CLEAR(self->stats);
    Py_CLEAR(self->frame_state);
    Py_CLEAR(self->timebase);
    Py_CLEAR(self->expire);
    Py_CLEAR(self->settle);
    Py_CLEAR(self->fallback);
    Py_CLEAR(self->contact_type);
    Py_CLEAR(self->frame_type);
    Py_CLEAR(self->nan);
    for (int i = 0; i < 256; i++)
        Py_CLEAR(self->routes[i]);
    return 0;
}

static void FrameReader_dealloc(FrameReader *self)
{
    PyObject_GC_UnTrack(self);
    FrameReader_clear(self);
    PyMem_Free(self->slots);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* ---- decoding --------------------------------------------------------------------- */

/* Timebase.frame_time */
static int frame_time(FrameReader *self, double host_t, int has_scan, long long scan, double *out)
{
    PyObject *tb = self->timebase;
    PyObject *last_t_o = SLOT(tb, self->tb_last_t), *last_host_o = SLOT(tb, self->tb_last_host);
    PyObject *last_scan_o = SLOT(tb, self->tb_last_scan), *unit_o = need_slot(tb, self->tb_unit, "unit_s");
    if (last_t_o == NULL || last_host_o == NULL || last_scan_o == NULL || unit_o == NULL) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_AttributeError, "frame reader: the timebase is not set up");
        return -1;
    }
    double t = host_t;
    int have_last_t = last_t_o != Py_None;
    double last_t = have_last_t ? PyFloat_AsDouble(last_t_o) : 0.0;
    if (have_last_t && last_t == -1.0 && PyErr_Occurred())
        return -1;
    if (has_scan && last_scan_o != Py_None && have_last_t && last_host_o != Py_None) {
        double last_host = PyFloat_AsDouble(last_host_o);
        long long last_scan = PyLong_AsLongLong(last_scan_o);
        double unit = PyFloat_AsDouble(unit_o);
        if (PyErr_Occurred())
            return -1;
        double gap = host_t - last_host;
        if (0.0 <= gap && gap <= self->resync_after) {
            long long delta = 0;
            if (self->scan_modulus > 0) {
                delta = (scan - last_scan) % self->scan_modulus;
                if (delta < 0)
                    delta += self->scan_modulus;
            }
            double device_t = last_t + (double)delta * unit;
            if (fabs(device_t - host_t) <= self->max_drift)
                t = device_t;
            else if (add_long(tb, self->tb_resyncs, "resyncs", 1) < 0)
                return -1;
        }
    }
    PyObject *host = PyFloat_FromDouble(host_t);
    PyObject *scan_o = has_scan ? PyLong_FromLongLong(scan) : Py_NewRef(Py_None);
    if (host == NULL || scan_o == NULL) {
        Py_XDECREF(host);
        Py_XDECREF(scan_o);
        return -1;
    }
    put(tb, self->tb_last_host, host);
    put(tb, self->tb_last_scan, scan_o);
    if (have_last_t && t < last_t)
        t = last_t;
    if (put_double(tb, self->tb_last_t, t) < 0)
        return -1;
    *out = t;
    return 0;
}

/* HidDecoder._slot_key for the rules other than KEY; -1: no slot */
static long long slot_key(FrameReader *self, int has_id, long long contact_id, long long position, long long max_contacts)
{
    long long key;
    if (!has_id || self->slot_rule == RULE_CONTACTNUMBER)
        key = position;
    else if (self->slot_rule == RULE_CONTACTID_MINUS_ONE)
        key = contact_id - 1;
    else if (self->slot_rule == RULE_CYPRESS)
        key = (contact_id != 0 || position == 0) ? contact_id : -1;
    else
        key = contact_id;
    return (key < 0 || key >= max_contacts) ? -1 : key;
}

/* dict.pop(key, None) without the value: 1 removed, 0 absent, -1 error */
static int dict_discard(PyObject *dict, PyObject *key)
{
    PyObject *value = PyDict_GetItemWithError(dict, key);
    if (value == NULL)
        return PyErr_Occurred() ? -1 : 0;
    return PyDict_DelItem(dict, key) < 0 ? -1 : 1;
}

static int release(FrameReader *self, PyObject *live_key)
{
    int gone = dict_discard(self->live, live_key);
    if (gone <= 0)
        return gone;
    if (PyDict_DelItem(self->seen_at, live_key) < 0)
        return -1;
    if (PyDict_GET_SIZE(self->missed) && dict_discard(self->missed, live_key) < 0)
        return -1;
    return 0;
}

static PyObject *new_contact(FrameReader *self, PyObject *id, PyObject *t, double x, double y, double major,
                             double minor, double angle, double pressure, int confidence)
{
    PyObject *c = self->contact_type->tp_alloc(self->contact_type, 0);
    if (c == NULL)
        return NULL;
    PyObject *values[N_CONTACT];
    values[C_ID] = Py_NewRef(id);
    values[C_T] = Py_NewRef(t);
    values[C_X] = PyFloat_FromDouble(x);
    values[C_Y] = PyFloat_FromDouble(y);
    values[C_MAJOR] = isnan(major) ? Py_NewRef(self->nan) : PyFloat_FromDouble(major);
    values[C_MINOR] = isnan(minor) ? Py_NewRef(self->nan) : PyFloat_FromDouble(minor);
    values[C_ANGLE] = isnan(angle) ? Py_NewRef(self->nan) : PyFloat_FromDouble(angle);
    values[C_PRESSURE] = isnan(pressure) ? Py_NewRef(self->nan) : PyFloat_FromDouble(pressure);
    values[C_CONFIDENCE] = Py_NewRef(confidence ? Py_True : Py_False);
    values[C_KIND] = Py_NewRef(self->kind);
    int failed = 0;
    for (int j = 0; j < N_CONTACT; j++) {
        if (values[j] == NULL)
            failed = 1;
        SLOT(c, self->c_off[j]) = values[j];
    }
    if (failed) {
        Py_DECREF(c);
        PyErr_NoMemory();
        return NULL;
    }
    return c;
}

/* One slot of the report: HidDecoder._read_slots' loop body. 0: done, -1: error. */
static int read_slot(FrameReader *self, const Slot *slot, const uint8_t *payload, long long position,
                     PyObject *t_obj, PyObject *frame_t_obj)
{
    const Field *f = slot->f;
    int has_tip = f[F_TIP].present, has_in_range = f[F_IN_RANGE].present, has_conf = f[F_CONFIDENCE].present;
    long long tip = has_tip ? read_field(payload, &f[F_TIP]) : 0;
    long long in_range = has_in_range ? read_field(payload, &f[F_IN_RANGE]) : 0;
    long long confidence = has_conf ? read_field(payload, &f[F_CONFIDENCE]) : 0;
    if (self->check_valid) {
        int valid = 1;
        if (self->valid_inrange && has_in_range)
            valid = in_range != 0;
        if (self->nsmu && has_tip)
            valid = tip != 0;
        if (self->valid_confidence && has_conf)
            valid = confidence != 0;
        if (!valid)
            return 0;
    }
    long long key;
    if (self->slot_rule == RULE_KEY) {
        key = self->id_as_key && f[F_CONTACT_ID].present ? read_field(payload, &f[F_CONTACT_ID]) : position;
    } else {
        long long max_contacts;
        if (get_long(self->state, self->st_max_contacts, "max_contacts", &max_contacts) < 0)
            return -1;
        int has_id = f[F_CONTACT_ID].present;
        key = slot_key(self, has_id, has_id ? read_field(payload, &f[F_CONTACT_ID]) : 0, position, max_contacts);
        if (key < 0)
            return 0;
    }
    PyObject *live_key = PyLong_FromLongLong((key << 8) | self->rid);
    if (live_key == NULL)
        return -1;
    int status = -1;
    if (self->ignore_duplicates) {
        int dup = PySet_Contains(self->seen, live_key);
        if (dup < 0)
            goto done;
        if (dup) {
            status = add_long(self->stats, self->ss_duplicates, "duplicates", 1);
            goto done;
        }
    }
    if (PySet_Add(self->seen, live_key) < 0)
        goto done;
    int active;
    if (has_tip && self->mode != MODE_MOUSE)
        active = tip != 0;
    else if (self->mode == MODE_MOUSE)
        active = f[F_BUTTON].present && read_field(payload, &f[F_BUTTON]) != 0;
    else
        active = has_in_range ? in_range != 0 : self->mode == MODE_FINGER;
    if (!active) {
        status = release(self, live_key);
        goto done;
    }
    double x = ((double)read_field(payload, &f[F_X]) - self->x_min) * self->sx;
    x = x < 0.0 ? 0.0 : (x > self->width_mm ? self->width_mm : x);
    double y = ((double)read_field(payload, &f[F_Y]) - self->y_min) * self->sy;
    y = y < 0.0 ? 0.0 : (y > self->height_mm ? self->height_mm : y);
    double major = Py_NAN, minor = Py_NAN, angle = Py_NAN;
    if (f[F_WIDTH].present) {
        major = (double)read_field(payload, &f[F_WIDTH]) * slot->w_scale;
        minor = f[F_HEIGHT].present ? (double)read_field(payload, &f[F_HEIGHT]) * slot->h_scale : major;
        if (f[F_AZIMUTH].present)
            angle = py_fmod(((double)read_field(payload, &f[F_AZIMUTH]) - slot->az_min) * slot->az_scale, Py_MATH_PI);
        else
            angle = major >= minor ? 0.0 : Py_MATH_PI / 2;
        if (major < minor) {
            double swap = major;
            major = minor;
            minor = swap;
        }
    }
    double pressure = f[F_PRESSURE].present ? ((double)read_field(payload, &f[F_PRESSURE]) - slot->p_min) * slot->p_inv
                                            : Py_NAN;
    PyObject *previous = PyDict_GetItemWithError(self->live, live_key); /* borrowed */
    PyObject *touch_id;
    if (previous == NULL) {
        if (PyErr_Occurred())
            goto done;
        long long next_id;
        if (get_long(self->state, self->st_next_id, "next_id", &next_id) < 0)
            goto done;
        touch_id = PyLong_FromLongLong(next_id);
        if (touch_id == NULL || put_long(self->state, self->st_next_id, next_id + 1) < 0) {
            Py_XDECREF(touch_id);
            goto done;
        }
    } else {
        touch_id = SLOT(previous, self->c_off[C_ID]);
        if (touch_id == NULL) {
            PyErr_SetString(PyExc_AttributeError, "frame reader: a live contact has no id");
            goto done;
        }
        Py_INCREF(touch_id);
        if (PyDict_GET_SIZE(self->missed) && dict_discard(self->missed, live_key) < 0) {
            Py_DECREF(touch_id);
            goto done;
        }
    }
    PyObject *contact = new_contact(self, touch_id, frame_t_obj, x, y, major, minor, angle, pressure,
                                    has_conf ? confidence != 0 : 1);
    Py_DECREF(touch_id);
    if (contact == NULL)
        goto done;
    int failed = PyDict_SetItem(self->live, live_key, contact);
    Py_DECREF(contact);
    if (failed < 0 || PyDict_SetItem(self->seen_at, live_key, t_obj) < 0)
        goto done;
    status = 0;
done:
    Py_DECREF(live_key);
    return status;
}

/* True when every live key is in seen (HidDecoder._sync's live.keys() <= seen). */
static int all_seen(FrameReader *self)
{
    if (PyDict_GET_SIZE(self->live) > PySet_GET_SIZE(self->seen))
        return 0;
    Py_ssize_t pos = 0;
    PyObject *key, *value;
    while (PyDict_Next(self->live, &pos, &key, &value)) {
        int in = PySet_Contains(self->seen, key);
        if (in <= 0)
            return in;
    }
    return 1;
}

static PyObject *emit(FrameReader *self, PyObject *frames, PyObject *frame_t_obj)
{
    Py_ssize_t n = PyDict_GET_SIZE(self->live);
    PyObject *was = need_slot(self->state, self->st_nonempty, "last_frame_nonempty");
    if (was == NULL)
        goto fail;
    if (n == 0 && !PyObject_IsTrue(was))
        return frames;
    PyObject *contacts = PyTuple_New(n);
    if (contacts == NULL)
        goto fail;
    Py_ssize_t pos = 0, i = 0;
    PyObject *key, *value;
    while (PyDict_Next(self->live, &pos, &key, &value))
        PyTuple_SET_ITEM(contacts, i++, Py_NewRef(value));
    put(self->state, self->st_nonempty, Py_NewRef(n ? Py_True : Py_False));
    if (add_long(self->stats, self->ss_frames, "frames", 1) < 0) {
        Py_DECREF(contacts);
        goto fail;
    }
    PyObject *frame = self->frame_type->tp_alloc(self->frame_type, 0);
    if (frame == NULL) {
        Py_DECREF(contacts);
        goto fail;
    }
    SLOT(frame, self->fr_t) = Py_NewRef(frame_t_obj);
    SLOT(frame, self->fr_device) = Py_NewRef(self->device_id);
    SLOT(frame, self->fr_contacts) = contacts;
    int failed = PyList_Append(frames, frame);
    Py_DECREF(frame);
    if (failed < 0)
        goto fail;
    return frames;
fail:
    Py_DECREF(frames);
    return NULL;
}

/* A report of this layout, already routed, checked and counted. */
static PyObject *decode(FrameReader *self, PyObject *t_obj, const uint8_t *data)
{
    double t = PyFloat_AsDouble(t_obj);
    if (t == -1.0 && PyErr_Occurred())
        return NULL;
    const uint8_t *payload = data + self->id_bytes;
    PyObject *frames;
    PyObject *last_o = need_slot(self->state, self->st_last_host, "last_report_host");
    if (last_o == NULL)
        return NULL;
    double last = last_o == Py_None ? 0.0 : PyFloat_AsDouble(last_o);
    if (last == -1.0 && PyErr_Occurred())
        return NULL;
    if (last_o != Py_None && t - last > self->silence)
        frames = PyObject_CallOneArg(self->expire, t_obj);
    else
        frames = PyList_New(0);
    if (frames == NULL)
        return NULL;
    if (!PyList_Check(frames)) {
        PyErr_SetString(PyExc_TypeError, "frame reader: expire() must return a list");
        goto fail;
    }
    put(self->state, self->st_last_host, Py_NewRef(t_obj));
    PyObject *fs = self->frame_state;
    long long scan = self->scan.present ? read_field(payload, &self->scan) : 0;
    long long received, expected;
    if (get_long(fs, self->fs_received, "received", &received) < 0 || get_long(fs, self->fs_expected, "expected", &expected) < 0)
        goto fail;
    int nslots = self->nslots;
    if (self->count.present) { /* HidDecoder._count_frame */
        long long count = read_field(payload, &self->count);
        PyObject *prev = need_slot(fs, self->fs_prev_scan, "prev_scan");
        if (prev == NULL)
            goto fail;
        int scan_changed = 1;
        if (prev != Py_None && self->scan.present) {
            long long p = PyLong_AsLongLong(prev);
            if (p == -1 && PyErr_Occurred())
                goto fail;
            scan_changed = p != scan;
        } else if (prev == Py_None && !self->scan.present) {
            scan_changed = 0;
        }
        if (self->win8_ptp && received == 0 && scan_changed) {
            expected = count;
        } else if (count > 0) {
            long long max_contacts;
            if (get_long(self->state, self->st_max_contacts, "max_contacts", &max_contacts) < 0)
                goto fail;
            if (max_contacts < count && (double)count <= self->max_max_contacts &&
                put_long(self->state, self->st_max_contacts, count) < 0)
                goto fail;
            expected = count;
        }
        if (put_long(fs, self->fs_expected, expected) < 0)
            goto fail;
        if (self->limited) {
            long long room = expected - received;
            nslots = room < 0 ? 0 : (room < nslots ? (int)room : nslots);
        }
    }
    PyObject *scan_o = self->scan.present ? PyLong_FromLongLong(scan) : Py_NewRef(Py_None);
    if (scan_o == NULL)
        goto fail;
    put(fs, self->fs_prev_scan, scan_o);
    PyObject *frame_t_obj;
    if (received == 0) {
        double frame_t;
        if (frame_time(self, t, self->scan.present, scan, &frame_t) < 0 || put_double(fs, self->fs_frame_t, frame_t) < 0)
            goto fail;
    }
    frame_t_obj = need_slot(fs, self->fs_frame_t, "frame_t");
    if (frame_t_obj == NULL)
        goto fail;
    Py_INCREF(frame_t_obj);
    long long position = received;
    for (int k = 0; k < nslots; k++) {
        if (read_slot(self, &self->slots[k], payload, position, t_obj, frame_t_obj) < 0) {
            Py_DECREF(frame_t_obj);
            goto fail;
        }
        position++;
    }
    if (put_long(fs, self->fs_received, position) < 0)
        goto fail_t;
    if (self->count.present && position < expected) {
        Py_DECREF(frame_t_obj);
        if (add_long(self->stats, self->ss_continued, "continued_frames", 1) < 0)
            goto fail;
        return frames;
    }
    int complete = all_seen(self);
    if (complete < 0)
        goto fail_t;
    if (!complete) {
        PyObject *r = PyObject_CallNoArgs(self->settle);
        if (r == NULL)
            goto fail_t;
        Py_DECREF(r);
    }
    if (put_long(fs, self->fs_received, 0) < 0 || PySet_Clear(self->seen) < 0)
        goto fail_t;
    frames = emit(self, frames, frame_t_obj);
    Py_DECREF(frame_t_obj);
    return frames;
fail_t:
    Py_DECREF(frame_t_obj);
fail:
    Py_DECREF(frames);
    return NULL;
}

static int args_t_data(PyObject *const *args, Py_ssize_t nargs, Py_buffer *view)
{
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "expected (t, data)");
        return -1;
    }
    return PyObject_GetBuffer(args[1], view, PyBUF_SIMPLE);
}

/* decode(t, data): a report of this layout that HidDecoder.feed routed, checked, counted */
static PyObject *FrameReader_decode(FrameReader *self, PyObject *const *args, Py_ssize_t nargs)
{
    Py_buffer view;
    if (args_t_data(args, nargs, &view) < 0)
        return NULL;
    PyObject *result;
    if (view.len < self->need) { /* feed checked it: this is a programming error */
        PyErr_SetString(PyExc_ValueError, "frame reader: report shorter than its layout");
        result = NULL;
    } else {
        result = decode(self, args[0], (const uint8_t *)view.buf);
    }
    PyBuffer_Release(&view);
    return result;
}

/* feed(t, data): a whole HidDecoder.feed; anything but a full report of a routed layout
 * goes to the Python fallback, which counts it and says what is wrong */
static PyObject *FrameReader_feed(FrameReader *self, PyObject *const *args, Py_ssize_t nargs)
{
    Py_buffer view;
    if (args_t_data(args, nargs, &view) < 0)
        return NULL;
    FrameReader *route = self;
    if (self->uses_ids)
        route = view.len > 0 ? self->routes[((const uint8_t *)view.buf)[0]] : NULL;
    PyObject *result;
    if (route == NULL || view.len < route->need) {
        PyBuffer_Release(&view);
        return PyObject_Vectorcall(self->fallback, args, nargs, NULL);
    }
    if (add_long(route->stats, route->ss_reports, "reports", 1) < 0)
        result = NULL;
    else
        result = decode(route, args[0], (const uint8_t *)view.buf);
    PyBuffer_Release(&view);
    return result;
}

/* route(readers): the readers feed() hands reports to, by their report ids */
static PyObject *FrameReader_route(FrameReader *self, PyObject *readers)
{
    if (!PyList_Check(readers)) {
        PyErr_SetString(PyExc_TypeError, "route() takes a list of frame readers");
        return NULL;
    }
    for (Py_ssize_t i = 0; i < PyList_GET_SIZE(readers); i++) {
        PyObject *r = PyList_GET_ITEM(readers, i);
        if (!PyObject_TypeCheck(r, Py_TYPE(self))) {
            PyErr_SetString(PyExc_TypeError, "route() takes a list of frame readers");
            return NULL;
        }
    }
    for (Py_ssize_t i = 0; i < PyList_GET_SIZE(readers); i++) {
        FrameReader *r = (FrameReader *)PyList_GET_ITEM(readers, i);
        Py_INCREF(r);
        Py_XSETREF(self->routes[r->rid], r);
    }
    Py_RETURN_NONE;
}

static PyMethodDef FrameReader_methods[] = {
    {"decode", (PyCFunction)(void (*)(void))FrameReader_decode, METH_FASTCALL,
     "decode(t, data) -> list[Frame]: a report of this layout, already checked and counted."},
    {"feed", (PyCFunction)(void (*)(void))FrameReader_feed, METH_FASTCALL,
     "feed(t, data) -> list[Frame]: HidDecoder.feed for the routed layouts."},
    {"route", (PyCFunction)FrameReader_route, METH_O, "route(readers): the readers feed() hands reports to."},
    {NULL, NULL, 0, NULL}};

static PyTypeObject FrameReaderType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "fwd.drivers.hid._framereader.FrameReader",
    .tp_basicsize = sizeof(FrameReader),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC,
    .tp_doc = "The HID decoder's hot path for one contact report layout (see fastpath.py).",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)FrameReader_init,
    .tp_dealloc = (destructor)FrameReader_dealloc,
    .tp_traverse = (traverseproc)FrameReader_traverse,
    .tp_clear = (inquiry)FrameReader_clear,
    .tp_methods = FrameReader_methods,
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_framereader",
                                    "The HID decoder's hot path, compiled (optional; decoder.py is the reference, fastpath.py builds it).", -1,
                                    NULL};

PyMODINIT_FUNC PyInit__framereader(void)
{
    return module_of_one_type(&module, &FrameReaderType, "FrameReader", 1);
}
