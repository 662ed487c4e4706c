/* fwd.drivers.tuio._steadyframe: a TUIO source's steady cursor frames, compiled (optional).
 *
 * One SteadyReader per source stream whose next frames can differ from its last only in the
 * cursors' positions and the frame id (steady.py decides when, and builds the spec). For a
 * datagram of its layout it does what FrameLayout.read, FrameOrder.judge (for a frame in
 * order), and SourceStream.apply do: check the layout's fixed bytes and session ids, read the
 * positions and the frame id, write each position over its session's placement, and make
 * the frame. State stays in the stream's Python objects (slots dataclasses), read and written
 * in place through their member offsets. Whatever else a datagram might be is handed back
 * (None) before anything is written, so Python decodes it as if this reader were not there.
 * The Python path is the reference; tests/test_tuio_steady.py compares the two.
 */
#include "../_slotspec.h"
#include <stdint.h>
#include <string.h>

enum { C_ID, C_T, C_X, C_Y, C_MAJOR, C_MINOR, C_ANGLE, C_PRESSURE, C_CONFIDENCE, C_KIND, N_CONTACT };
static const char *CONTACT_NAMES[N_CONTACT] = {
    "id", "t", "x", "y", "major", "minor", "angle", "pressure", "confidence", "kind"};

typedef struct {
    PyObject_HEAD
    /* the layout */
    Py_ssize_t length, nfixed, fseq_offset;
    Py_ssize_t *fixed_offset, *fixed_size;
    char *fixed_bytes; /* the fixed parts, one after another */
    int n;             /* sets, and contacts */
    int ready;         /* initialised in full: a reader whose __init__ failed reads nothing */
    Py_ssize_t *set_offset;
    int32_t *session_id; /* by set */
    double *x, *y;       /* by set, this datagram's */
    /* the contacts, in session order */
    int *set_of;
    PyObject **contact_id, **placement;
    int flip_x, flip_y;
    double width_mm, height_mm, release_timeout;
    PyObject *stream, *order, *major, *minor, *angle, *pressure, *confidence, *kind;
    PyTypeObject *contact_type, *frame_type;
    /* member offsets */
    Py_ssize_t c_off[N_CONTACT], fr_t, fr_device, fr_contacts, pl_x, pl_y;
    Py_ssize_t st_steady, st_last_seen, st_last_t, st_frames, st_device;
    Py_ssize_t or_last_fseq, or_last_t, or_late_run;
} SteadyReader;

/* ---- slots of Python objects, by offset ------------------------------------------- */

/* a slot's float: 1, or 0 when it holds anything else (Python compares an int with a float
   exactly, and subtracts one from another as it is; a double of either may round) */
static int slot_float(PyObject *obj, Py_ssize_t off, const char *name, double *out)
{
    PyObject *v = need_slot(obj, off, name);
    if (v == NULL)
        return -1;
    if (!PyFloat_CheckExact(v))
        return 0;
    *out = PyFloat_AS_DOUBLE(v);
    return 1;
}

/* ---- big-endian OSC values --------------------------------------------------------- */

static inline uint32_t be32(const unsigned char *p)
{
    return ((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | (uint32_t)p[3];
}

static inline double be_float(const unsigned char *p)
{
    uint32_t bits = be32(p);
    float value;
    memcpy(&value, &bits, sizeof value);
    return (double)value; /* what struct's ">f" makes of the same four bytes */
}

/* ---- the spec ---------------------------------------------------------------------- */

static int ssize_item(PyObject *spec, const char *key, Py_ssize_t *out)
{
    PyObject *v = item(spec, key);
    if (v == NULL)
        return -1;
    *out = PyLong_AsSsize_t(v);
    return (*out == -1 && PyErr_Occurred()) ? -1 : 0;
}

static int bool_item(PyObject *spec, const char *key, int *out)
{
    PyObject *v = item(spec, key);
    if (v == NULL)
        return -1;
    *out = PyObject_IsTrue(v);
    return *out < 0 ? -1 : 0;
}

static int parse_fixed(SteadyReader *self, PyObject *fixed)
{
    if (!PyList_Check(fixed)) {
        PyErr_SetString(PyExc_TypeError, "steady reader spec: fixed must be a list of (offset, bytes)");
        return -1;
    }
    Py_ssize_t n = PyList_GET_SIZE(fixed), total = 0;
    self->fixed_offset = PyMem_Calloc(n + 1, sizeof(Py_ssize_t));
    self->fixed_size = PyMem_Calloc(n + 1, sizeof(Py_ssize_t));
    if (self->fixed_offset == NULL || self->fixed_size == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        Py_ssize_t offset;
        PyObject *chunk;
        if (!PyArg_ParseTuple(PyList_GET_ITEM(fixed, k), "nS", &offset, &chunk))
            return -1;
        Py_ssize_t size = PyBytes_GET_SIZE(chunk);
        if (offset < 0 || offset + size > self->length) {
            PyErr_SetString(PyExc_ValueError, "steady reader spec: a fixed part outside the datagram");
            return -1;
        }
        self->fixed_offset[k] = offset;
        self->fixed_size[k] = size;
        total += size;
    }
    self->fixed_bytes = PyMem_Malloc(total + 1);
    if (self->fixed_bytes == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    char *at = self->fixed_bytes;
    for (Py_ssize_t k = 0; k < n; k++) {
        PyObject *chunk = PyTuple_GET_ITEM(PyList_GET_ITEM(fixed, k), 1);
        memcpy(at, PyBytes_AS_STRING(chunk), self->fixed_size[k]);
        at += self->fixed_size[k];
    }
    self->nfixed = n;
    return 0;
}

static int parse_sets(SteadyReader *self, PyObject *offsets, PyObject *ids)
{
    if (!PyList_Check(offsets) || !PyList_Check(ids) || PyList_GET_SIZE(offsets) != PyList_GET_SIZE(ids) ||
        PyList_GET_SIZE(offsets) < 1 || PyList_GET_SIZE(offsets) > 4096) {
        PyErr_SetString(PyExc_ValueError, "steady reader spec: set_offsets and session_ids must be lists alike");
        return -1;
    }
    int n = (int)PyList_GET_SIZE(offsets);
    self->set_offset = PyMem_Calloc(n, sizeof(Py_ssize_t));
    self->session_id = PyMem_Calloc(n, sizeof(int32_t));
    self->x = PyMem_Calloc(n, sizeof(double));
    self->y = PyMem_Calloc(n, sizeof(double));
    if (!self->set_offset || !self->session_id || !self->x || !self->y) {
        PyErr_NoMemory();
        return -1;
    }
    for (int k = 0; k < n; k++) {
        Py_ssize_t offset = PyLong_AsSsize_t(PyList_GET_ITEM(offsets, k));
        long id = PyLong_AsLong(PyList_GET_ITEM(ids, k));
        if (PyErr_Occurred())
            return -1;
        if (offset < 0 || offset + 12 > self->length || id < INT32_MIN || id > INT32_MAX) {
            PyErr_SetString(PyExc_ValueError, "steady reader spec: a set outside the datagram, or its id");
            return -1;
        }
        self->set_offset[k] = offset;
        self->session_id[k] = (int32_t)id;
    }
    self->n = n;
    return 0;
}

static int parse_contacts(SteadyReader *self, PyObject *contacts)
{
    if (!PyList_Check(contacts) || PyList_GET_SIZE(contacts) != self->n) {
        PyErr_SetString(PyExc_ValueError, "steady reader spec: one contact per set");
        return -1;
    }
    int n = self->n;
    self->set_of = PyMem_Calloc(n, sizeof(int));
    self->contact_id = PyMem_Calloc(n, sizeof(PyObject *));
    self->placement = PyMem_Calloc(n, sizeof(PyObject *));
    if (!self->set_of || !self->contact_id || !self->placement) {
        PyErr_NoMemory();
        return -1;
    }
    for (int j = 0; j < n; j++) {
        int k;
        PyObject *id, *placement;
        if (!PyArg_ParseTuple(PyList_GET_ITEM(contacts, j), "iOO", &k, &id, &placement))
            return -1;
        if (k < 0 || k >= n) {
            PyErr_SetString(PyExc_ValueError, "steady reader spec: a contact of no set");
            return -1;
        }
        self->set_of[j] = k;
        Py_INCREF(id);
        self->contact_id[j] = id;
        Py_INCREF(placement);
        self->placement[j] = placement;
    }
    return 0;
}

static int resolve_offsets(SteadyReader *self)
{
    for (int j = 0; j < N_CONTACT; j++)
        if ((self->c_off[j] = type_member_offset(self->contact_type, CONTACT_NAMES[j])) < 0)
            return -1;
    PyObject *placement = self->placement[0];
    if ((self->fr_t = type_member_offset(self->frame_type, "t")) < 0 ||
        (self->fr_device = type_member_offset(self->frame_type, "device")) < 0 ||
        (self->fr_contacts = type_member_offset(self->frame_type, "contacts")) < 0 ||
        (self->pl_x = member_offset(placement, "x")) < 0 || (self->pl_y = member_offset(placement, "y")) < 0 ||
        (self->st_steady = member_offset(self->stream, "steady")) < 0 ||
        (self->st_last_seen = member_offset(self->stream, "last_seen")) < 0 ||
        (self->st_last_t = member_offset(self->stream, "_last_t")) < 0 ||
        (self->st_frames = member_offset(self->stream, "frames")) < 0 ||
        (self->st_device = member_offset(self->stream, "frames_device")) < 0 ||
        (self->or_last_fseq = member_offset(self->order, "last_fseq")) < 0 ||
        (self->or_last_t = member_offset(self->order, "last_t")) < 0 ||
        (self->or_late_run = member_offset(self->order, "late_run")) < 0)
        return -1;
    for (int j = 1; j < self->n; j++)
        if (Py_TYPE(self->placement[j]) != Py_TYPE(placement)) {
            PyErr_SetString(PyExc_TypeError, "steady reader spec: placements of more than one type");
            return -1;
        }
    return 0;
}

static int SteadyReader_init(SteadyReader *self, PyObject *args, PyObject *kwds)
{
    PyObject *spec, *v;
    if (!PyArg_ParseTuple(args, "O!", &PyDict_Type, &spec))
        return -1;
    if (self->n || self->fixed_offset != NULL) { /* once, even if that failed: its arrays are not made twice */
        PyErr_SetString(PyExc_RuntimeError, "steady reader: already initialised");
        return -1;
    }
    if (ssize_item(spec, "length", &self->length) < 0 || ssize_item(spec, "fseq_offset", &self->fseq_offset) < 0)
        return -1;
    if (self->fseq_offset < 0 || self->fseq_offset + 4 > self->length) {
        PyErr_SetString(PyExc_ValueError, "steady reader spec: the frame id outside the datagram");
        return -1;
    }
    if ((v = item(spec, "fixed")) == NULL || parse_fixed(self, v) < 0)
        return -1;
    PyObject *offsets = item(spec, "set_offsets"), *ids = item(spec, "session_ids");
    if (offsets == NULL || ids == NULL || parse_sets(self, offsets, ids) < 0)
        return -1;
    if ((v = item(spec, "contacts")) == NULL || parse_contacts(self, v) < 0)
        return -1;
    if (bool_item(spec, "flip_x", &self->flip_x) < 0 || bool_item(spec, "flip_y", &self->flip_y) < 0 ||
        double_item(spec, "width_mm", &self->width_mm) < 0 || double_item(spec, "height_mm", &self->height_mm) < 0 ||
        double_item(spec, "release_timeout", &self->release_timeout) < 0 ||
        object_item(spec, "stream", &self->stream) < 0 || object_item(spec, "order", &self->order) < 0 ||
        object_item(spec, "major", &self->major) < 0 || object_item(spec, "minor", &self->minor) < 0 ||
        object_item(spec, "angle", &self->angle) < 0 || object_item(spec, "pressure", &self->pressure) < 0 ||
        object_item(spec, "confidence", &self->confidence) < 0 || object_item(spec, "kind", &self->kind) < 0)
        return -1;
    PyObject *contact_type = item(spec, "contact_type"), *frame_type = item(spec, "frame_type");
    if (contact_type == NULL || frame_type == NULL)
        return -1;
    if (!PyType_Check(contact_type) || !PyType_Check(frame_type)) {
        PyErr_SetString(PyExc_TypeError, "steady reader spec: contact_type and frame_type must be types");
        return -1;
    }
    Py_INCREF(contact_type);
    self->contact_type = (PyTypeObject *)contact_type;
    Py_INCREF(frame_type);
    self->frame_type = (PyTypeObject *)frame_type;
    if (resolve_offsets(self) < 0)
        return -1;
    self->ready = 1;
    return 0;
}

/* ---- reading ----------------------------------------------------------------------- */

/* Whether ``b`` (``self->length`` bytes) is a frame this reader may read, at time ``t``: its
   layout's fixed bytes, the same sessions in the same sets, every position inside the unit
   square (else the full reader repairs and counts it), a source not silent for its release
   timeout (else the decoder's tick releases it first), a frame id in order, and the
   stream's times floats, as ``t`` is (an int is compared exactly in Python). Reads the
   positions into self->x, self->y, and the stream's last frame time into *last_t; writes
   nothing else. -1: an error is set. */
static int readable(SteadyReader *self, const unsigned char *b, double t, int32_t *fseq, double *last_t)
{
    const char *fixed = self->fixed_bytes;
    for (Py_ssize_t k = 0; k < self->nfixed; k++) {
        if (memcmp(b + self->fixed_offset[k], fixed, self->fixed_size[k]) != 0)
            return 0;
        fixed += self->fixed_size[k];
    }
    for (int k = 0; k < self->n; k++) {
        const unsigned char *set = b + self->set_offset[k];
        if ((int32_t)be32(set) != self->session_id[k])
            return 0;
        double x = be_float(set + 4), y = be_float(set + 8);
        if (!(x >= 0.0 && x <= 1.0 && y >= 0.0 && y <= 1.0))
            return 0; /* NaN fails too */
        self->x[k] = x;
        self->y[k] = y;
    }
    double last_seen;
    int ok = slot_float(self->stream, self->st_last_seen, "last_seen", &last_seen);
    if (ok > 0)
        ok = slot_float(self->stream, self->st_last_t, "_last_t", last_t);
    if (ok <= 0)
        return ok;
    if (t - last_seen >= self->release_timeout)
        return 0;
    *fseq = (int32_t)be32(b + self->fseq_offset);
    PyObject *last_fseq = SLOT(self->order, self->or_last_fseq);
    if (*fseq >= 0 && last_fseq != NULL && last_fseq != Py_None) {
        long long last = PyLong_AsLongLong(last_fseq);
        if (last == -1 && PyErr_Occurred())
            return -1;
        if (*fseq < last)
            return 0; /* late, or a restart: FrameOrder.judge decides */
    }
    return 1;
}

/* FrameOrder.judge's "accept", and the decoder's note of when the source was last seen */
static int accept(SteadyReader *self, int32_t fseq, PyObject *t)
{
    if (fseq >= 0) {
        PyObject *id = PyLong_FromLong(fseq), *zero = PyLong_FromLong(0);
        if (id == NULL || zero == NULL) {
            Py_XDECREF(id);
            Py_XDECREF(zero);
            return -1;
        }
        put(self->order, self->or_last_fseq, id);
        put(self->order, self->or_late_run, zero);
    }
    Py_INCREF(t);
    put(self->order, self->or_last_t, t);
    Py_INCREF(t);
    put(self->stream, self->st_last_seen, t);
    return 0;
}

static PyObject *new_contact(SteadyReader *self, int j, PyObject *t, PyObject *x, PyObject *y)
{
    PyObject *c = self->contact_type->tp_alloc(self->contact_type, 0);
    if (c == NULL)
        return NULL;
    PyObject *values[N_CONTACT] = {self->contact_id[j], t, x, y, self->major, self->minor, self->angle,
                                   self->pressure, self->confidence, self->kind};
    for (int k = 0; k < N_CONTACT; k++) {
        Py_INCREF(values[k]);
        SLOT(c, self->c_off[k]) = values[k];
    }
    return c;
}

/* SourceStream.apply of a steady frame: each position over its placement, the frame's contacts */
static PyObject *apply(SteadyReader *self, PyObject *t_arg, double t, double last_t)
{
    PyObject *frame_t = t < last_t ? SLOT(self->stream, self->st_last_t) : t_arg; /* never before the last */
    Py_INCREF(frame_t);
    PyObject *contacts = PyTuple_New(self->n), *frame = NULL;
    if (contacts == NULL)
        goto fail;
    for (int j = 0; j < self->n; j++) {
        int k = self->set_of[j];
        double x = (self->flip_x ? 1.0 - self->x[k] : self->x[k]) * self->width_mm;
        double y = (self->flip_y ? 1.0 - self->y[k] : self->y[k]) * self->height_mm;
        PyObject *xo = PyFloat_FromDouble(x), *yo = PyFloat_FromDouble(y);
        if (xo == NULL || yo == NULL) {
            Py_XDECREF(xo);
            Py_XDECREF(yo);
            goto fail;
        }
        PyObject *c = new_contact(self, j, frame_t, xo, yo);
        put(self->placement[j], self->pl_x, xo); /* the contact holds its own references */
        put(self->placement[j], self->pl_y, yo);
        if (c == NULL)
            goto fail;
        PyTuple_SET_ITEM(contacts, j, c);
    }
    PyObject *frames = SLOT(self->stream, self->st_frames), *device = SLOT(self->stream, self->st_device);
    if (frames == NULL || device == NULL) {
        PyErr_SetString(PyExc_AttributeError, "steady reader: the stream's frames or device is not set");
        goto fail;
    }
    long long frames_said = PyLong_AsLongLong(frames);
    if (frames_said == -1 && PyErr_Occurred())
        goto fail;
    PyObject *count = PyLong_FromLongLong(frames_said + 1);
    if (count == NULL)
        goto fail;
    Py_INCREF(device); /* held: making the frame may collect garbage, and a finalizer may rename the stream */
    frame = self->frame_type->tp_alloc(self->frame_type, 0);
    if (frame == NULL) {
        Py_DECREF(count);
        Py_DECREF(device);
        goto fail;
    }
    put(self->stream, self->st_frames, count);
    Py_INCREF(frame_t);
    put(self->stream, self->st_last_t, frame_t);
    SLOT(frame, self->fr_device) = device; /* the reference taken above */
    SLOT(frame, self->fr_t) = frame_t; /* the reference taken above */
    SLOT(frame, self->fr_contacts) = contacts;
    return frame;
fail:
    Py_DECREF(frame_t);
    Py_XDECREF(contacts);
    return NULL;
}

/* read(data, t) -> Frame | None */
static PyObject *SteadyReader_read(SteadyReader *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "read(data, t) takes two arguments");
        return NULL;
    }
    PyObject *data = args[0];
    if (!self->ready) {
        PyErr_SetString(PyExc_RuntimeError, "steady reader: not initialised");
        return NULL;
    }
    if (!PyBytes_CheckExact(data) || PyBytes_GET_SIZE(data) != self->length ||
        SLOT(self->stream, self->st_steady) != (PyObject *)self || !PyFloat_CheckExact(args[1]))
        Py_RETURN_NONE; /* another layout, the stream changed since, or a time not a float: Python's */
    double t = PyFloat_AS_DOUBLE(args[1]), last_t;
    int32_t fseq = -1;
    int ok = readable(self, (const unsigned char *)PyBytes_AS_STRING(data), t, &fseq, &last_t);
    if (ok <= 0) {
        if (ok < 0)
            return NULL;
        Py_RETURN_NONE;
    }
    if (accept(self, fseq, args[1]) < 0)
        return NULL;
    return apply(self, args[1], t, last_t);
}

/* ---- the type ---------------------------------------------------------------------- */

static int SteadyReader_traverse(SteadyReader *self, visitproc visit, void *arg)
{
    Py_VISIT(self->stream);
    Py_VISIT(self->order);
    Py_VISIT(self->contact_type);
    Py_VISIT(self->frame_type);
    if (self->placement != NULL)
        for (int j = 0; j < self->n; j++)
            Py_VISIT(self->placement[j]);
    return 0;
}

static int SteadyReader_clear(SteadyReader *self)
{
    Py_CLEAR(self->stream);
    Py_CLEAR(self->order);
    Py_CLEAR(self->major);
    Py_CLEAR(self->minor);
    Py_CLEAR(self->angle);
    Py_CLEAR(self->pressure);
    Py_CLEAR(self->confidence);
    Py_CLEAR(self->kind);
    Py_CLEAR(self->contact_type);
    Py_CLEAR(self->frame_type);
    for (int j = 0; j < self->n; j++) {
        if (self->placement != NULL)
            Py_CLEAR(self->placement[j]);
        if (self->contact_id != NULL)
            Py_CLEAR(self->contact_id[j]);
    }
    self->n = 0;
    self->ready = 0; /* read() refuses from now on */
    return 0;
}

static void SteadyReader_dealloc(SteadyReader *self)
{
    PyObject_GC_UnTrack(self);
    SteadyReader_clear(self); /* the arrays' objects first, while their length is known */
    PyMem_Free(self->fixed_offset);
    PyMem_Free(self->fixed_size);
    PyMem_Free(self->fixed_bytes);
    PyMem_Free(self->set_offset);
    PyMem_Free(self->session_id);
    PyMem_Free(self->x);
    PyMem_Free(self->y);
    PyMem_Free(self->set_of);
    PyMem_Free(self->contact_id);
    PyMem_Free(self->placement);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyMethodDef SteadyReader_methods[] = {
    {"read", (PyCFunction)(void (*)(void))SteadyReader_read, METH_FASTCALL,
     "read(data, t) -> Frame | None: the stream's frame of this steady datagram; None leaves it to Python."},
    {NULL, NULL, 0, NULL}};

static PyTypeObject SteadyReaderType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "fwd.drivers.tuio._steadyframe.SteadyReader",
    .tp_basicsize = sizeof(SteadyReader),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC,
    .tp_doc = "A TUIO source's steady cursor frames, read in one call (see steady.py).",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)SteadyReader_init,
    .tp_dealloc = (destructor)SteadyReader_dealloc,
    .tp_traverse = (traverseproc)SteadyReader_traverse,
    .tp_clear = (inquiry)SteadyReader_clear,
    .tp_methods = SteadyReader_methods,
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_steadyframe",
                                    "A TUIO source's steady cursor frames, compiled (optional; steady.py builds it).", -1,
                                    NULL};

PyMODINIT_FUNC PyInit__steadyframe(void)
{
    return module_of_one_type(&module, &SteadyReaderType, "SteadyReader", 2);
}
