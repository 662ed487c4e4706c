/* What fwd's compiled hot paths share: Python objects' slots read and written by member
 * offset, a spec dict's items, and a module of one type with its spec's version.
 *
 * The decoders' state lives in slots dataclasses; the compiled readers work on those very
 * objects, so the Python paths and the compiled ones share it. A module is used only when
 * its SPEC_VERSION is the one the Python side builds specs for, so a stale build of an
 * older checkout is ignored instead of misreading its input.
 */
#ifndef FWD_SLOTSPEC_H
#define FWD_SLOTSPEC_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <structmember.h>

#ifndef Py_T_OBJECT_EX
#define Py_T_OBJECT_EX T_OBJECT_EX
#endif

#define SLOT(obj, off) (*(PyObject **)((char *)(obj) + (off)))

static void put(PyObject *obj, Py_ssize_t off, PyObject *value) /* steals value */
{
    PyObject *old = SLOT(obj, off);
    SLOT(obj, off) = value;
    Py_XDECREF(old);
}

static PyObject *need_slot(PyObject *obj, Py_ssize_t off, const char *name)
{
    PyObject *v = SLOT(obj, off);
    if (v == NULL)
        PyErr_Format(PyExc_AttributeError, "compiled reader: %s is not set", name);
    return v;
}

static Py_ssize_t type_member_offset(PyTypeObject *type, const char *name)
{
    PyObject *descr = PyObject_GetAttrString((PyObject *)type, name);
    if (descr == NULL)
        return -1;
    Py_ssize_t offset = -1;
    if (PyObject_TypeCheck(descr, &PyMemberDescr_Type)) {
        PyMemberDef *member = ((PyMemberDescrObject *)descr)->d_member;
        if (member->type == Py_T_OBJECT_EX)
            offset = member->offset;
    }
    Py_DECREF(descr);
    if (offset < 0)
        PyErr_Format(PyExc_TypeError, "compiled reader: %s.%s is not an object slot", type->tp_name, name);
    return offset;
}

static Py_ssize_t member_offset(PyObject *obj, const char *name)
{
    return type_member_offset(Py_TYPE(obj), name);
}

static PyObject *item(PyObject *spec, const char *key)
{
    PyObject *v = PyDict_GetItemString(spec, key); /* borrowed */
    if (v == NULL && !PyErr_Occurred())
        PyErr_Format(PyExc_KeyError, "compiled reader spec lacks %s", key);
    return v;
}

static int double_item(PyObject *spec, const char *key, double *out)
{
    PyObject *v = item(spec, key);
    if (v == NULL)
        return -1;
    *out = PyFloat_AsDouble(v);
    return (*out == -1.0 && PyErr_Occurred()) ? -1 : 0;
}

static int object_item(PyObject *spec, const char *key, PyObject **out)
{
    PyObject *v = item(spec, key);
    if (v == NULL)
        return -1;
    Py_INCREF(v);
    Py_XSETREF(*out, v);
    return 0;
}

/* the module ``def`` with its one type, under ``name``, and SPEC_VERSION */
static PyObject *module_of_one_type(struct PyModuleDef *def, PyTypeObject *type, const char *name, int spec_version)
{
    if (PyType_Ready(type) < 0)
        return NULL;
    PyObject *m = PyModule_Create(def);
    if (m == NULL)
        return NULL;
    if (PyModule_AddIntConstant(m, "SPEC_VERSION", spec_version) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    Py_INCREF(type);
    if (PyModule_AddObject(m, name, (PyObject *)type) < 0) {
        Py_DECREF(type);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}

#endif
