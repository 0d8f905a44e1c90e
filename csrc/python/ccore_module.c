/* gimbalkit._ccore: the CPython binding of the C core (csrc/).
 *
 * Two parts:
 *  - array kernels of gimbalkit.quat over C-contiguous float64 numpy arrays; they
 *    return a status code and leave validation messages to the Python layer
 *    (gimbalkit/quat/_compiled.py);
 *  - `Filter`, a base type holding the state of one C filter. The Python classes in
 *    gimbalkit/compiled_filters.py derive from it and from the Python reference filter,
 *    so `update` (METH_FASTCALL, no per-call allocation but the returned array),
 *    `reset` and the state properties come from here, everything else from the
 *    reference.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <math.h>
#include <string.h>

#include "gk_classic.h"
#include "gk_complementary.h"
#include "gk_covariance.h"
#include "gk_madgwick.h"
#include "gk_mahony.h"
#include "gk_quat_array.h"
#include "gk_robust.h"
#include "gk_slerp_avx512.h"

/* ------------------------------------------------------------------ array helpers */

/* Rows of `width` doubles of a C-contiguous, aligned, native-byte-order float64 array; -1
 * with TypeError else. An output (`writeable`) must also be writeable: the kernels write
 * through the pointer, so a read-only view (np.frombuffer over bytes, a broadcast) would
 * otherwise be mutated behind numpy's back. A float64 of the other byte order ('>f8' on
 * x86/ARM) has NPY_DOUBLE as its type number but its bytes would be read as garbage. */
static Py_ssize_t array_rows(PyObject *obj, int width, double **data, const char *name, int writeable)
{
    if (!PyArray_Check(obj)) {
        PyErr_Format(PyExc_TypeError, "%s must be a numpy array", name);
        return -1;
    }
    PyArrayObject *a = (PyArrayObject *)obj;
    if (PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_ISNOTSWAPPED(a) || !PyArray_IS_C_CONTIGUOUS(a)
        || !PyArray_ISALIGNED(a)) {
        PyErr_Format(PyExc_TypeError, "%s must be a C-contiguous, aligned, native-byte-order float64 array",
                     name);
        return -1;
    }
    if (writeable && !PyArray_ISWRITEABLE(a)) {
        PyErr_Format(PyExc_ValueError, "%s is read-only; pass a writeable output array", name);
        return -1;
    }
    npy_intp size = PyArray_SIZE(a);
    if (size % width) {
        PyErr_Format(PyExc_ValueError, "%s must hold rows of %d values", name, width);
        return -1;
    }
    *data = (double *)PyArray_DATA(a);
    return (Py_ssize_t)(size / width);
}

/* Row step of an input of `rows` rows against an output of n rows: broadcast one row. */
static int row_step(Py_ssize_t rows, Py_ssize_t n, int width, size_t *step, const char *name)
{
    if (rows == n) {
        *step = (size_t)width;
        return 0;
    }
    if (rows == 1) {
        *step = 0;
        return 0;
    }
    PyErr_Format(PyExc_ValueError, "%s has %zd rows, expected %zd or 1", name, rows, n);
    return -1;
}

static PyObject *status_result(GkStatus s)
{
    return PyLong_FromLong((long)s);
}

/* binary kernel: f(a, a_step, b, b_step, out, n) */
typedef GkStatus (*BinaryKernel)(const double *, size_t, const double *, size_t, double *, size_t);

static PyObject *run_binary(PyObject *const *args, Py_ssize_t nargs, BinaryKernel kernel, int wa,
                            int wb, int wo, const char *fname)
{
    if (nargs != 3) {
        PyErr_Format(PyExc_TypeError, "%s(a, b, out) takes 3 arguments", fname);
        return NULL;
    }
    double *a, *b, *out;
    Py_ssize_t na = array_rows(args[0], wa, &a, "a", 0);
    if (na < 0)
        return NULL;
    Py_ssize_t nb = array_rows(args[1], wb, &b, "b", 0);
    if (nb < 0)
        return NULL;
    Py_ssize_t n = array_rows(args[2], wo, &out, "out", 1);
    if (n < 0)
        return NULL;
    size_t sa, sb;
    if (row_step(na, n, wa, &sa, "a") || row_step(nb, n, wb, &sb, "b"))
        return NULL;
    GkStatus s;
    Py_BEGIN_ALLOW_THREADS
    s = kernel(a, sa, b, sb, out, (size_t)n);
    Py_END_ALLOW_THREADS
    return status_result(s);
}

static PyObject *py_multiply(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    return run_binary(args, nargs, gk_multiply_array, 4, 4, 4, "multiply");
}

static PyObject *py_rotate(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    return run_binary(args, nargs, gk_rotate_array, 4, 3, 3, "rotate");
}

static PyObject *py_slerp(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "slerp(q0, q1, t, threshold, out) takes 5 arguments");
        return NULL;
    }
    double *q0, *q1, *t, *out;
    Py_ssize_t n0 = array_rows(args[0], 4, &q0, "q0", 0);
    if (n0 < 0)
        return NULL;
    Py_ssize_t n1 = array_rows(args[1], 4, &q1, "q1", 0);
    if (n1 < 0)
        return NULL;
    Py_ssize_t nt = array_rows(args[2], 1, &t, "t", 0);
    if (nt < 0)
        return NULL;
    double threshold = PyFloat_AsDouble(args[3]);
    if (threshold == -1.0 && PyErr_Occurred())
        return NULL;
    Py_ssize_t n = array_rows(args[4], 4, &out, "out", 1);
    if (n < 0)
        return NULL;
    size_t s0, s1, st;
    if (row_step(n0, n, 4, &s0, "q0") || row_step(n1, n, 4, &s1, "q1") || row_step(nt, n, 1, &st, "t"))
        return NULL;
    GkStatus s;
    Py_BEGIN_ALLOW_THREADS
    s = gk_slerp_array(q0, s0, q1, s1, t, st, threshold, out, (size_t)n);
    Py_END_ALLOW_THREADS
    return status_result(s);
}

/* slerp_avx512([on]) -> bool: whether batch slerp's first pass runs the AVX-512 build;
 * with an argument, switch it off (False) or back on where the CPU has it. For tests and
 * benchmarks that compare the two passes. */
static PyObject *py_slerp_avx512(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs > 1) {
        PyErr_SetString(PyExc_TypeError, "slerp_avx512([on]) takes at most 1 argument");
        return NULL;
    }
#if GK_HAVE_SLERP_AVX512
    if (nargs == 1) {
        const int on = PyObject_IsTrue(args[0]);
        if (on < 0)
            return NULL;
        gk_slerp_avx512_select(on);
    }
    return PyBool_FromLong(gk_slerp_avx512_active());
#else
    if (nargs == 1 && PyObject_IsTrue(args[0]) < 0)
        return NULL;
    Py_RETURN_FALSE;
#endif
}

typedef GkStatus (*UnaryKernel)(const double *, double *, size_t);

static PyObject *run_unary(PyObject *const *args, Py_ssize_t nargs, UnaryKernel kernel, int wi,
                           int wo, const char *fname)
{
    if (nargs != 2) {
        PyErr_Format(PyExc_TypeError, "%s(a, out) takes 2 arguments", fname);
        return NULL;
    }
    double *a, *out;
    Py_ssize_t na = array_rows(args[0], wi, &a, "a", 0);
    if (na < 0)
        return NULL;
    Py_ssize_t n = array_rows(args[1], wo, &out, "out", 1);
    if (n < 0)
        return NULL;
    if (na != n) {
        PyErr_Format(PyExc_ValueError, "%s: input has %zd rows, out %zd", fname, na, n);
        return NULL;
    }
    GkStatus s;
    Py_BEGIN_ALLOW_THREADS
    s = kernel(a, out, (size_t)n);
    Py_END_ALLOW_THREADS
    return status_result(s);
}

static PyObject *py_to_matrix(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    return run_unary(args, nargs, gk_to_matrix_array, 4, 9, "to_matrix");
}

static PyObject *py_from_matrix(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    return run_unary(args, nargs, gk_from_matrix_array, 9, 4, "from_matrix");
}

static int parse_sequence(PyObject *axes, PyObject *intrinsic, GkEulerSequence *seq)
{
    if (!PyTuple_Check(axes) || PyTuple_GET_SIZE(axes) != 3) {
        PyErr_SetString(PyExc_TypeError, "axes must be a tuple of 3 axis indices");
        return -1;
    }
    for (int k = 0; k < 3; k++) {
        long v = PyLong_AsLong(PyTuple_GET_ITEM(axes, k));
        if (v < 0 || v > 2) {
            if (!PyErr_Occurred())
                PyErr_SetString(PyExc_ValueError, "axis indices must be 0, 1 or 2");
            return -1;
        }
        seq->axes[k] = (int)v;
    }
    if (seq->axes[0] == seq->axes[1] || seq->axes[1] == seq->axes[2]) {
        PyErr_SetString(PyExc_ValueError, "consecutive Euler axes must differ");
        return -1;
    }
    int t = PyObject_IsTrue(intrinsic);
    if (t < 0)
        return -1;
    seq->intrinsic = t;
    return 0;
}

/* from_euler(axes, intrinsic, angles, scale, out) */
static PyObject *py_from_euler(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "from_euler(axes, intrinsic, angles, scale, out) takes 5 arguments");
        return NULL;
    }
    GkEulerSequence seq;
    if (parse_sequence(args[0], args[1], &seq))
        return NULL;
    double *a, *out;
    Py_ssize_t na = array_rows(args[2], 3, &a, "angles", 0);
    if (na < 0)
        return NULL;
    double scale = PyFloat_AsDouble(args[3]);
    if (scale == -1.0 && PyErr_Occurred())
        return NULL;
    Py_ssize_t n = array_rows(args[4], 4, &out, "out", 1);
    if (n < 0)
        return NULL;
    if (na != n) {
        PyErr_SetString(PyExc_ValueError, "from_euler: angles and out differ in rows");
        return NULL;
    }
    GkStatus s;
    Py_BEGIN_ALLOW_THREADS
    s = gk_from_euler_array(seq, a, scale, out, (size_t)n);
    Py_END_ALLOW_THREADS
    return status_result(s);
}

/* to_euler(axes, intrinsic, q, tolerance, unit, out) -> (status, n_locked) */
static PyObject *py_to_euler(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "to_euler(axes, intrinsic, q, tolerance, unit, out) takes 6 arguments");
        return NULL;
    }
    GkEulerSequence seq;
    if (parse_sequence(args[0], args[1], &seq))
        return NULL;
    double *q, *out;
    Py_ssize_t nq = array_rows(args[2], 4, &q, "q", 0);
    if (nq < 0)
        return NULL;
    double tol = PyFloat_AsDouble(args[3]);
    if (tol == -1.0 && PyErr_Occurred())
        return NULL;
    double unit = PyFloat_AsDouble(args[4]);
    if (unit == -1.0 && PyErr_Occurred())
        return NULL;
    Py_ssize_t n = array_rows(args[5], 3, &out, "out", 1);
    if (n < 0)
        return NULL;
    if (nq != n) {
        PyErr_SetString(PyExc_ValueError, "to_euler: q and out differ in rows");
        return NULL;
    }
    GkStatus s;
    size_t locked = 0;
    Py_BEGIN_ALLOW_THREADS
    s = gk_to_euler_array(seq, q, tol, unit, out, (size_t)n, &locked);
    Py_END_ALLOW_THREADS
    return Py_BuildValue("(in)", (int)s, (Py_ssize_t)locked);
}

/* ------------------------------------------------------------------ filters */

typedef enum {
    KIND_NONE = 0,
    KIND_MADGWICK,
    KIND_MAHONY,
    KIND_COMPLEMENTARY,
    KIND_ROBUST
} FilterKind;

typedef struct {
    PyObject_HEAD
    FilterKind kind;
    double dt;     /* default step, s (1 / rate) */
    double max_dt; /* longer steps are gaps, s (gimbalkit/filters/base.py, Time) */
    union {
        GkMadgwick madgwick;
        GkMahony mahony;
        GkComplementary complementary;
        GkRobust robust;
    } u;
    GkCovariance cov; /* the flagship's error covariance (gk_covariance.h) */
    bool has_cov;     /* cov is configured (_configure_covariance) */
} FilterObject;

static PyObject *filter_new(PyTypeObject *type, PyObject *args, PyObject *kwds)
{
    (void)args;
    (void)kwds;
    FilterObject *self = (FilterObject *)type->tp_alloc(type, 0);
    if (self)
        self->kind = KIND_NONE;
    return (PyObject *)self;
}

/* One sample at step dt >= 0 (validated by the caller); the classics get the timing
 * rules applied here (gk_classic_timing), the flagship applies them itself. */
static void filter_step(FilterObject *f, const double g[3], const double a[3], const double *m, double dt,
                        bool track)
{
    bool predict = true;
    if (f->kind != KIND_ROBUST)
        dt = gk_classic_timing(dt, f->dt, f->max_dt, &predict);
    switch (f->kind) {
    case KIND_MADGWICK:
        gk_madgwick_update(&f->u.madgwick, g, a, m, dt, predict);
        break;
    case KIND_MAHONY:
        gk_mahony_update(&f->u.mahony, g, a, m, dt, predict);
        break;
    case KIND_COMPLEMENTARY:
        gk_complementary_update(&f->u.complementary, g, a, m, dt, predict);
        break;
    case KIND_ROBUST: {
        const bool started = f->u.robust.initialised;
        gk_robust_update(&f->u.robust, g, a, m, dt);
        if (track && f->has_cov)
            gk_covariance_track(&f->cov, &f->u.robust, g, a, dt, started);
        break;
    }
    default:
        break;
    }
}

static GkQuaternion filter_quaternion(const FilterObject *f)
{
    switch (f->kind) {
    case KIND_MADGWICK:
        return f->u.madgwick.q;
    case KIND_MAHONY:
        return f->u.mahony.q;
    case KIND_COMPLEMENTARY:
        return f->u.complementary.q;
    case KIND_ROBUST:
        return gk_robust_quaternion(&f->u.robust);
    default:
        return GK_QUAT_IDENTITY;
    }
}

static PyObject *new_vector(const double *v, npy_intp n)
{
    PyObject *out = PyArray_SimpleNew(1, &n, NPY_DOUBLE);
    if (out)
        memcpy(PyArray_DATA((PyArrayObject *)out), v, (size_t)n * sizeof(double));
    return out;
}

static PyObject *new_quaternion(GkQuaternion q)
{
    const double v[4] = {q.w, q.x, q.y, q.z};
    return new_vector(v, 4);
}

/* Read a 3-vector from a float64 ndarray, a tuple/list, or any sequence of numbers. */
static int read3(PyObject *o, double v[3], const char *name)
{
    if (PyArray_CheckExact(o)) {
        PyArrayObject *a = (PyArrayObject *)o;
        /* Native float64 only: any other byte order goes the sequence way, whose item
         * conversion respects it. */
        if (PyArray_TYPE(a) == NPY_DOUBLE && PyArray_ISNOTSWAPPED(a) && PyArray_NDIM(a) == 1
            && PyArray_DIM(a, 0) == 3) {
            const char *p = PyArray_BYTES(a);
            const npy_intp s = PyArray_STRIDE(a, 0);
            memcpy(&v[0], p, sizeof(double));
            memcpy(&v[1], p + s, sizeof(double));
            memcpy(&v[2], p + 2 * s, sizeof(double));
            return 0;
        }
    }
    PyObject *seq = PySequence_Fast(o, "");
    if (!seq) {
        PyErr_Format(PyExc_ValueError, "gyr, acc (and mag) must each be 3 numbers; got %s=%R", name, o);
        return -1;
    }
    if (PySequence_Fast_GET_SIZE(seq) != 3) {
        PyErr_Format(PyExc_ValueError, "gyr, acc (and mag) must each be 3 numbers; got %s=%R", name, o);
        Py_DECREF(seq);
        return -1;
    }
    PyObject **items = PySequence_Fast_ITEMS(seq);
    for (int k = 0; k < 3; k++) {
        PyObject *it = items[k];
        v[k] = PyFloat_CheckExact(it) ? PyFloat_AS_DOUBLE(it) : PyFloat_AsDouble(it);
        if (v[k] == -1.0 && PyErr_Occurred()) {
            PyErr_Clear();
            PyErr_Format(PyExc_ValueError, "gyr, acc (and mag) must each be 3 numbers; got %s=%R", name, o);
            Py_DECREF(seq);
            return -1;
        }
    }
    Py_DECREF(seq);
    return 0;
}

static int check_configured(FilterObject *f)
{
    if (f->kind == KIND_NONE) {
        PyErr_SetString(PyExc_RuntimeError, "compiled filter used before _configure()");
        return -1;
    }
    return 0;
}

/* update(gyr, acc, mag=None, dt=None) -> ndarray (4,) */
static PyObject *filter_update(FilterObject *f, PyObject *const *args, Py_ssize_t nargs, PyObject *kwnames)
{
    PyObject *gyr = NULL, *acc = NULL, *mag = Py_None, *dto = Py_None;
    if (nargs > 4) {
        PyErr_SetString(PyExc_TypeError, "update() takes at most 4 arguments (gyr, acc, mag, dt)");
        return NULL;
    }
    if (nargs > 0)
        gyr = args[0];
    if (nargs > 1)
        acc = args[1];
    if (nargs > 2)
        mag = args[2];
    if (nargs > 3)
        dto = args[3];
    if (kwnames) {
        Py_ssize_t nk = PyTuple_GET_SIZE(kwnames);
        for (Py_ssize_t k = 0; k < nk; k++) {
            PyObject *key = PyTuple_GET_ITEM(kwnames, k);
            PyObject *val = args[nargs + k];
            PyObject **slot = NULL;
            if (PyUnicode_CompareWithASCIIString(key, "gyr") == 0)
                slot = &gyr;
            else if (PyUnicode_CompareWithASCIIString(key, "acc") == 0)
                slot = &acc;
            else if (PyUnicode_CompareWithASCIIString(key, "mag") == 0)
                slot = &mag;
            else if (PyUnicode_CompareWithASCIIString(key, "dt") == 0)
                slot = &dto;
            if (!slot) {
                PyErr_Format(PyExc_TypeError, "update() got an unexpected keyword argument '%U'", key);
                return NULL;
            }
            *slot = val;
        }
    }
    if (!gyr || !acc) {
        PyErr_SetString(PyExc_TypeError, "update() needs gyr and acc");
        return NULL;
    }
    if (check_configured(f))
        return NULL;
    double g[3], a[3], m[3];
    if (read3(gyr, g, "gyr") || read3(acc, a, "acc"))
        return NULL;
    const double *mp = NULL;
    if (mag != Py_None) {
        if (read3(mag, m, "mag"))
            return NULL;
        mp = m;
    }
    double dt = f->dt;
    if (dto != Py_None) {
        /* The messages of gimbalkit.filters.base.check_dt, word for word. */
        dt = PyFloat_AsDouble(dto);
        if (dt == -1.0 && PyErr_Occurred()) {
            PyErr_Clear();
            PyErr_Format(PyExc_ValueError, "dt must be a time step in s, got %R", dto);
            return NULL;
        }
        if (!isfinite(dt) || dt < 0.0) {
            PyObject *v = PyFloat_FromDouble(dt);
            if (v) {
                if (!isfinite(dt))
                    PyErr_Format(PyExc_ValueError, "dt must be a finite time step in s, got %R", v);
                else
                    PyErr_Format(PyExc_ValueError,
                                 "dt must not be negative (the sample is before the previous one), got %R s", v);
                Py_DECREF(v);
            }
            return NULL;
        }
    }
    filter_step(f, g, a, mp, dt, true);
    return new_quaternion(filter_quaternion(f));
}

/* An (N, 3) native-byte-order float64 array of any strides, read row by row without a copy. */
typedef struct {
    const char *base;
    npy_intp row, col; /* byte strides */
} Rows3;

static Py_ssize_t rows3(PyObject *obj, Rows3 *r, const char *name)
{
    if (!PyArray_Check(obj)) {
        PyErr_Format(PyExc_TypeError, "%s must be a numpy array", name);
        return -1;
    }
    PyArrayObject *a = (PyArrayObject *)obj;
    if (PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_ISNOTSWAPPED(a) || !PyArray_ISALIGNED(a)
        || PyArray_NDIM(a) != 2 || PyArray_DIM(a, 1) != 3) {
        PyErr_Format(PyExc_TypeError, "%s must be an aligned, native-byte-order float64 array of shape (N, 3)",
                     name);
        return -1;
    }
    r->base = PyArray_BYTES(a);
    r->row = PyArray_STRIDE(a, 0);
    r->col = PyArray_STRIDE(a, 1);
    return (Py_ssize_t)PyArray_DIM(a, 0);
}

static inline void row3(const Rows3 *r, Py_ssize_t i, double v[3])
{
    const char *p = r->base + i * r->row;
    v[0] = *(const double *)p;
    v[1] = *(const double *)(p + r->col);
    v[2] = *(const double *)(p + 2 * r->col);
}

/* Row i of a run's outputs: the orientation q, and q6 into out6 when there is one. */
static void put_rows(double *out, double *out6, Py_ssize_t i, GkQuaternion q, GkQuaternion q6)
{
    double *o = out + 4 * i;
    o[0] = q.w, o[1] = q.x, o[2] = q.y, o[3] = q.z;
    if (out6) {
        double *o6 = out6 + 4 * i;
        o6[0] = q6.w, o6[1] = q6.x, o6[2] = q6.y, o6[3] = q6.z;
    }
}

/* The flagship's 9D run: each sample's magnetometer step deferred past the next sample's
 * 6D part (gk_robust_update_deferred), for the same results as sample by sample. */
static void robust_run_deferred(GkRobust *r, const Rows3 *g, const Rows3 *a, const Rows3 *m, Py_ssize_t n,
                                double dt, const double *dts, double *out, double *out6)
{
    GkRobustDeferred d = {0};
    for (Py_ssize_t i = 0; i < n; i++) {
        double gv[3], av[3], mv[3];
        row3(g, i, gv);
        row3(a, i, av);
        row3(m, i, mv);
        GkQuaternion q, q6;
        if (gk_robust_update_deferred(r, &d, gv, av, mv, dts ? dts[i] : dt, &q, &q6))
            put_rows(out, out6, i - 1, q, q6);
        if (!d.pending)
            put_rows(out, out6, i, gk_robust_quaternion(r), r->q6);
    }
    if (d.pending) {
        GkQuaternion q, q6;
        gk_robust_flush(r, &d, &q, &q6);
        put_rows(out, out6, n - 1, q, q6);
    }
}

/* _run(gyr, acc, mag_or_None, out[, out6[, dt[, cov]]]): the update loop over (N, 3)
 * float64 arrays (any strides), writing C-contiguous (N, 4) orientations (and, for the
 * flagship, the 6D estimate of the same run into out6). dt: None for the default step,
 * or the (N,) C-contiguous float64 steps of each row (base.step_times), >= 0 and finite.
 * cov: None, or for the flagship a C-contiguous (N, 3, 3) output of the error covariance
 * after each row (tracked sample by sample, without the deferred magnetometer step);
 * without it the covariance is not tracked and is left at its prior. */
static PyObject *filter_run(FilterObject *f, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs < 4 || nargs > 7) {
        PyErr_SetString(PyExc_TypeError, "_run(gyr, acc, mag, out[, out6[, dt[, cov]]]) takes 4 to 7 arguments");
        return NULL;
    }
    if (check_configured(f))
        return NULL;
    Rows3 g, a, m;
    double *out, *out6 = NULL;
    const int has_mag = args[2] != Py_None;
    Py_ssize_t n = rows3(args[0], &g, "gyr");
    if (n < 0)
        return NULL;
    if (rows3(args[1], &a, "acc") != n)
        goto shape;
    if (has_mag && rows3(args[2], &m, "mag") != n)
        goto shape;
    if (array_rows(args[3], 4, &out, "out", 1) != n)
        goto shape;
    if (nargs >= 5 && args[4] != Py_None && array_rows(args[4], 4, &out6, "out6", 1) != n)
        goto shape;
    double *dts = NULL;
    if (nargs >= 6 && args[5] != Py_None && array_rows(args[5], 1, &dts, "dt", 0) != n)
        goto shape;
    double *cov = NULL;
    if (nargs == 7 && args[6] != Py_None) {
        if (array_rows(args[6], 9, &cov, "cov", 1) != n)
            goto shape;
        if (f->kind != KIND_ROBUST || !f->has_cov) {
            PyErr_SetString(PyExc_TypeError, "cov is only for the flagship filter with _configure_covariance");
            return NULL;
        }
    }
    if (out6 && f->kind != KIND_ROBUST) {
        PyErr_SetString(PyExc_TypeError, "out6 is only for the flagship filter");
        return NULL;
    }
    if (dts)
        for (Py_ssize_t i = 0; i < n; i++)
            if (!(dts[i] >= 0.0 && isfinite(dts[i]))) {
                PyErr_Format(PyExc_ValueError, "_run: dt[%zd] is negative or not finite", i);
                return NULL;
            }
    const double dt = f->dt;
    Py_BEGIN_ALLOW_THREADS
    if (f->kind == KIND_ROBUST && has_mag && !cov)
        robust_run_deferred(&f->u.robust, &g, &a, &m, n, dt, dts, out, out6);
    else
        for (Py_ssize_t i = 0; i < n; i++) {
            double gv[3], av[3], mv[3];
            row3(&g, i, gv);
            row3(&a, i, av);
            if (has_mag)
                row3(&m, i, mv);
            filter_step(f, gv, av, has_mag ? mv : NULL, dts ? dts[i] : dt, cov != NULL);
            /* A 6D run of the flagship reports its 6D estimate even after a 9D run. */
            const GkQuaternion q = (f->kind == KIND_ROBUST && !has_mag) ? f->u.robust.q6 : filter_quaternion(f);
            put_rows(out, out6, i, q, out6 ? f->u.robust.q6 : q); /* out6: the flagship only */
            if (cov)
                gk_covariance_output(&f->cov, cov + 9 * i);
        }
    if (!cov && f->has_cov && n > 0)
        gk_covariance_reset(&f->cov);
    Py_END_ALLOW_THREADS
    Py_RETURN_NONE;
shape:
    if (!PyErr_Occurred())
        PyErr_SetString(PyExc_ValueError, "_run: gyr, acc, mag and out must have the same number of rows");
    return NULL;
}

static PyObject *filter_reset(FilterObject *f, PyObject *unused)
{
    (void)unused;
    switch (f->kind) {
    case KIND_MADGWICK:
        gk_madgwick_reset(&f->u.madgwick);
        break;
    case KIND_MAHONY:
        gk_mahony_reset(&f->u.mahony);
        break;
    case KIND_COMPLEMENTARY:
        gk_complementary_reset(&f->u.complementary);
        break;
    case KIND_ROBUST:
        gk_robust_reset(&f->u.robust);
        if (f->has_cov)
            gk_covariance_reset(&f->cov);
        break;
    default: /* not configured yet: the reference __init__ resets before _configure */
        break;
    }
    Py_RETURN_NONE;
}

static int read_settings(PyObject *tuple, double *v, Py_ssize_t n)
{
    if (!PyTuple_Check(tuple) || PyTuple_GET_SIZE(tuple) != n) {
        PyErr_Format(PyExc_ValueError, "settings must be a tuple of %zd floats", n);
        return -1;
    }
    for (Py_ssize_t k = 0; k < n; k++) {
        v[k] = PyFloat_AsDouble(PyTuple_GET_ITEM(tuple, k));
        if (v[k] == -1.0 && PyErr_Occurred())
            return -1;
    }
    return 0;
}

/* _configure(kind, settings, dt): set the algorithm and its settings, and reset. */
static PyObject *filter_configure(FilterObject *f, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "_configure(kind, settings, dt, max_dt) takes 4 arguments");
        return NULL;
    }
    const char *kind = PyUnicode_AsUTF8(args[0]);
    if (!kind)
        return NULL;
    double dt = PyFloat_AsDouble(args[2]);
    if (dt == -1.0 && PyErr_Occurred())
        return NULL;
    double max_dt = PyFloat_AsDouble(args[3]);
    if (max_dt == -1.0 && PyErr_Occurred())
        return NULL;
    double v[GK_ROBUST_SETTINGS_COUNT];
    if (strcmp(kind, "madgwick") == 0) {
        if (read_settings(args[1], v, 1))
            return NULL;
        GkMadgwickSettings s = {v[0]};
        gk_madgwick_init(&f->u.madgwick, &s);
        f->kind = KIND_MADGWICK;
    } else if (strcmp(kind, "mahony") == 0) {
        if (read_settings(args[1], v, 3))
            return NULL;
        GkMahonySettings s = {v[0], v[1], v[2]};
        gk_mahony_init(&f->u.mahony, &s);
        f->kind = KIND_MAHONY;
    } else if (strcmp(kind, "complementary") == 0) {
        if (read_settings(args[1], v, 5))
            return NULL;
        GkComplementarySettings s = {v[0], v[1], v[2], v[3], v[4]};
        gk_complementary_init(&f->u.complementary, &s);
        f->kind = KIND_COMPLEMENTARY;
    } else if (strcmp(kind, "robust") == 0) {
        if (read_settings(args[1], v, GK_ROBUST_SETTINGS_COUNT))
            return NULL;
        GkRobustSettings s;
        gk_robust_settings_from_array(&s, v);
        gk_robust_init(&f->u.robust, &s, dt, max_dt);
        f->kind = KIND_ROBUST;
    } else {
        PyErr_Format(PyExc_ValueError, "unknown compiled filter kind %R", args[0]);
        return NULL;
    }
    f->dt = dt;
    f->max_dt = max_dt;
    Py_RETURN_NONE;
}

/* _configure_covariance(settings, tau_acc, tau_mag): the flagship's error model, reset. */
static PyObject *filter_configure_covariance(FilterObject *f, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "_configure_covariance(settings, tau_acc, tau_mag) takes 3 arguments");
        return NULL;
    }
    if (f->kind != KIND_ROBUST) {
        PyErr_SetString(PyExc_TypeError, "_configure_covariance is only for the flagship filter");
        return NULL;
    }
    double v[GK_COVARIANCE_SETTINGS_COUNT];
    if (read_settings(args[0], v, GK_COVARIANCE_SETTINGS_COUNT))
        return NULL;
    const double tau_acc = PyFloat_AsDouble(args[1]);
    if (tau_acc == -1.0 && PyErr_Occurred())
        return NULL;
    const double tau_mag = PyFloat_AsDouble(args[2]);
    if (tau_mag == -1.0 && PyErr_Occurred())
        return NULL;
    GkCovarianceSettings s;
    gk_covariance_settings_from_array(&s, v);
    gk_covariance_init(&f->cov, &s, tau_acc, tau_mag);
    f->has_cov = true;
    Py_RETURN_NONE;
}

/* _covariance: the flagship's error covariance, (3, 3), rad^2. */
static PyObject *filter_get_covariance(FilterObject *f, void *closure)
{
    (void)closure;
    if (f->kind != KIND_ROBUST || !f->has_cov) {
        PyErr_SetString(PyExc_AttributeError, "_covariance: only the flagship filter tracks a covariance");
        return NULL;
    }
    npy_intp dims[2] = {3, 3};
    PyObject *out = PyArray_SimpleNew(2, dims, NPY_DOUBLE);
    if (out)
        gk_covariance_output(&f->cov, (double *)PyArray_DATA((PyArrayObject *)out));
    return out;
}

static PyObject *filter_get_quaternion(FilterObject *f, void *closure)
{
    (void)closure;
    return new_quaternion(filter_quaternion(f));
}

static PyObject *filter_get_quaternion_6d(FilterObject *f, void *closure)
{
    (void)closure;
    if (f->kind != KIND_ROBUST) {
        PyErr_SetString(PyExc_AttributeError, "quaternion_6d");
        return NULL;
    }
    return new_quaternion(f->u.robust.q6);
}

static PyObject *filter_get_gyro_bias(FilterObject *f, void *closure)
{
    (void)closure;
    if (f->kind == KIND_MAHONY) {
        const GkVector b = f->u.mahony.bias;
        const double v[3] = {b.x, b.y, b.z};
        return new_vector(v, 3);
    }
    if (f->kind == KIND_ROBUST)
        return new_vector(f->u.robust.bias, 3);
    PyErr_SetString(PyExc_AttributeError, "gyro_bias");
    return NULL;
}

static PyObject *filter_get_gyro_scale(FilterObject *f, void *closure)
{
    (void)closure;
    if (f->kind != KIND_ROBUST) {
        PyErr_SetString(PyExc_AttributeError, "gyro_scale");
        return NULL;
    }
    return new_vector(f->u.robust.scale, 3);
}

/* Standard deviations of three consecutive states of the flagship's gyro error filter,
 * from state `first` on (0: the bias, 3: the scale), read off the 6x6 covariance. */
static PyObject *robust_error_sigmas(FilterObject *f, const char *name, int first)
{
    if (f->kind != KIND_ROBUST) {
        PyErr_SetString(PyExc_AttributeError, name);
        return NULL;
    }
    const double *P = f->u.robust.err_cov;
    const double v[3] = {sqrt(P[7 * first]), sqrt(P[7 * (first + 1)]), sqrt(P[7 * (first + 2)])};
    return new_vector(v, 3);
}

static PyObject *filter_get_gyro_scale_sigma(FilterObject *f, void *closure)
{
    (void)closure;
    return robust_error_sigmas(f, "gyro_scale_sigma", 3);
}

static PyObject *filter_get_gyro_bias_sigma(FilterObject *f, void *closure)
{
    (void)closure;
    return robust_error_sigmas(f, "gyro_bias_sigma", 0);
}

static PyObject *filter_get_at_rest(FilterObject *f, void *closure)
{
    (void)closure;
    if (f->kind != KIND_ROBUST) {
        PyErr_SetString(PyExc_AttributeError, "at_rest");
        return NULL;
    }
    return PyBool_FromLong(f->u.robust.at_rest);
}

static PyObject *filter_get_mag_disturbed(FilterObject *f, void *closure)
{
    (void)closure;
    if (f->kind != KIND_ROBUST) {
        PyErr_SetString(PyExc_AttributeError, "mag_disturbed");
        return NULL;
    }
    return PyBool_FromLong(gk_robust_mag_disturbed(&f->u.robust));
}

static PyObject *filter_get_hard_iron(FilterObject *f, void *closure)
{
    (void)closure;
    if (f->kind != KIND_ROBUST) {
        PyErr_SetString(PyExc_AttributeError, "hard_iron");
        return NULL;
    }
    const GkRobust *r = &f->u.robust;
    const double zero[3] = {0.0, 0.0, 0.0};
    return new_vector(r->hi_active ? r->hi : zero, 3);
}

/* _mag_online(enabled, seed): the flagship's online magnetometer calibration on or off,
 * seed None or a tuple of 14 floats (hard 3 uT, soft 9 row-major, field uT, residual %);
 * resets the filter. */
static PyObject *filter_mag_online(FilterObject *f, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "_mag_online(enabled, seed) takes 2 arguments");
        return NULL;
    }
    if (f->kind != KIND_ROBUST) {
        PyErr_SetString(PyExc_TypeError, "_mag_online: only the flagship has an online calibration");
        return NULL;
    }
    const int enabled = PyObject_IsTrue(args[0]);
    if (enabled < 0)
        return NULL;
    double v[14] = {0.0};
    const bool seeded = args[1] != Py_None;
    if (seeded && read_settings(args[1], v, 14))
        return NULL;
    gk_robust_mag_online(&f->u.robust, enabled, seeded ? v : NULL, seeded ? v + 3 : NULL, v[12], v[13]);
    Py_RETURN_NONE;
}

/* _mag_online_state(): None when off, else (hard (3,), soft (9,), field, residual %,
 * sigma_hard, converged, fits, filled regions (100,) of 0/1, stage). */
static PyObject *filter_mag_online_state(FilterObject *f, PyObject *unused)
{
    (void)unused;
    if (f->kind != KIND_ROBUST || !f->u.robust.mag_online)
        Py_RETURN_NONE;
    const GkMagOnline *c = &f->u.robust.mag_cal;
    double filled[GK_MAG_REGIONS];
    for (int k = 0; k < GK_MAG_REGIONS; k++)
        filled[k] = c->filled[k] ? 1.0 : 0.0;
    PyObject *hard = new_vector(c->hard, 3), *soft = new_vector(c->soft, 9), *fl = new_vector(filled, GK_MAG_REGIONS);
    if (!hard || !soft || !fl) {
        Py_XDECREF(hard);
        Py_XDECREF(soft);
        Py_XDECREF(fl);
        return NULL;
    }
    return Py_BuildValue("(NNdddOlNi)", hard, soft, c->field_uT, c->residual_pct, c->sigma_hard_uT,
                         c->converged ? Py_True : Py_False, c->fits, fl, c->stage);
}

static PyMethodDef filter_methods[] = {
    {"update", (PyCFunction)(void (*)(void))filter_update, METH_FASTCALL | METH_KEYWORDS,
     "update(gyr, acc, mag=None, dt=None) -> ndarray (4,): one sample (rad/s, m/s^2, uT, s)."},
    {"reset", (PyCFunction)filter_reset, METH_NOARGS, "Forget all state."},
    {"_run", (PyCFunction)(void (*)(void))filter_run, METH_FASTCALL,
     "_run(gyr, acc, mag, out[, out6[, dt]]): the update loop over float64 arrays, at the "
     "default step or each row's own (dt, shape (N,))."},
    {"_configure_covariance", (PyCFunction)(void (*)(void))filter_configure_covariance, METH_FASTCALL,
     "_configure_covariance(settings, tau_acc, tau_mag): the flagship's error covariance model, reset."},
    {"_configure", (PyCFunction)(void (*)(void))filter_configure, METH_FASTCALL,
     "_configure(kind, settings, dt, max_dt): choose the algorithm and settings, and reset."},
    {"_mag_online", (PyCFunction)(void (*)(void))filter_mag_online, METH_FASTCALL,
     "_mag_online(enabled, seed): the flagship's online magnetometer calibration; resets."},
    {"_mag_online_state", (PyCFunction)filter_mag_online_state, METH_NOARGS,
     "_mag_online_state() -> None or (hard, soft, field, residual, sigma_hard, converged, fits, filled, stage)."},
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef filter_getset[] = {
    {"quaternion", (getter)filter_get_quaternion, NULL, "Sensor-to-ENU orientation, (4,).", NULL},
    {"quaternion_6d", (getter)filter_get_quaternion_6d, NULL, "Gyro + accelerometer estimate, (4,).", NULL},
    {"gyro_bias", (getter)filter_get_gyro_bias, NULL, "Gyro bias estimate, rad/s, (3,).", NULL},
    {"gyro_scale", (getter)filter_get_gyro_scale, NULL, "Gyro scale-factor error estimate, 1, (3,).", NULL},
    {"gyro_scale_sigma", (getter)filter_get_gyro_scale_sigma, NULL,
     "Standard deviation of the scale-factor error estimate, 1, (3,).", NULL},
    {"gyro_bias_sigma", (getter)filter_get_gyro_bias_sigma, NULL, "Bias standard deviation, rad/s, (3,).", NULL},
    {"_covariance", (getter)filter_get_covariance, NULL, "Orientation error covariance, rad^2, (3, 3).", NULL},
    {"at_rest", (getter)filter_get_at_rest, NULL, "True while at rest.", NULL},
    {"mag_disturbed", (getter)filter_get_mag_disturbed, NULL, "True while the field is disturbed.", NULL},
    {"hard_iron", (getter)filter_get_hard_iron, NULL, "Sensor-fixed field offset being compensated, uT, (3,).", NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

static PyTypeObject FilterType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "gimbalkit._ccore.Filter",
    .tp_basicsize = sizeof(FilterObject),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_BASETYPE,
    .tp_doc = "State of one compiled filter; base of gimbalkit.compiled_filters' classes.",
    .tp_new = filter_new,
    .tp_methods = filter_methods,
    .tp_getset = filter_getset,
};

/* ------------------------------------------------------------------ module */

static PyMethodDef module_methods[] = {
    {"multiply", (PyCFunction)(void (*)(void))py_multiply, METH_FASTCALL, "multiply(p, q, out) -> status"},
    {"rotate", (PyCFunction)(void (*)(void))py_rotate, METH_FASTCALL, "rotate(q, v, out) -> status"},
    {"slerp", (PyCFunction)(void (*)(void))py_slerp, METH_FASTCALL, "slerp(q0, q1, t, threshold, out) -> status"},
    {"slerp_avx512", (PyCFunction)(void (*)(void))py_slerp_avx512, METH_FASTCALL,
     "slerp_avx512([on]) -> bool: the AVX-512 build of slerp's first pass is in use (switch it)."},
    {"to_matrix", (PyCFunction)(void (*)(void))py_to_matrix, METH_FASTCALL, "to_matrix(q, out) -> status"},
    {"from_matrix", (PyCFunction)(void (*)(void))py_from_matrix, METH_FASTCALL, "from_matrix(m, out) -> status"},
    {"from_euler", (PyCFunction)(void (*)(void))py_from_euler, METH_FASTCALL,
     "from_euler(axes, intrinsic, angles, scale, out) -> status"},
    {"to_euler", (PyCFunction)(void (*)(void))py_to_euler, METH_FASTCALL,
     "to_euler(axes, intrinsic, q, tolerance, unit, out) -> (status, n_locked)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef ccore_module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "gimbalkit._ccore",
    .m_doc = "Compiled core of gimbalkit: batch quaternion kernels and the filters (see csrc/).",
    .m_size = -1,
    .m_methods = module_methods,
};

PyMODINIT_FUNC PyInit__ccore(void)
{
    import_array();
    if (PyType_Ready(&FilterType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&ccore_module);
    if (!m)
        return NULL;
    Py_INCREF(&FilterType);
    if (PyModule_AddObject(m, "Filter", (PyObject *)&FilterType) < 0) {
        Py_DECREF(&FilterType);
        Py_DECREF(m);
        return NULL;
    }
    PyModule_AddIntConstant(m, "OK", GK_OK);
    PyModule_AddIntConstant(m, "NOT_FINITE", GK_NOT_FINITE);
    PyModule_AddIntConstant(m, "ZERO_NORM", GK_ZERO_NORM);
    PyModule_AddIntConstant(m, "ROBUST_SETTINGS_COUNT", GK_ROBUST_SETTINGS_COUNT);
    return m;
}
