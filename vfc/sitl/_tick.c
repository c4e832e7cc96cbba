/* vfc.sitl._tick: the harness's IMU-only controller tick in one C call, the same arithmetic as the Python.
 *
 *   imu_tick(kernel, imu, tick, t, readings_class, sample_class, est, dt, estimate_class, law, target)
 *       -> (readings, estimate or None, rotor commands or None)
 *
 * For a tick at which the IMU alone of the sensors is due and the attitude loop alone of the tasks
 * (vfc/sitl/simulation.py decides which), it does in one call what Simulation.step's Python does:
 *
 *   1. sim.sensors.Imu.sample(quad, t): the body rates and specific force of the kernel's state (the
 *      quad's state: Quadcopter keeps the kernel's) plus the IMU's biases and the next row of its noise
 *      (none when noise-free), as an ImuSample of sample_class; then SensorReadings(tick, t, imu, None,
 *      None, None) of readings_class. The IMU must be enabled (the caller checks).
 *   2. Estimator.update(readings, dt) through vfc._estimator's update (vfc/_estimator_api.h); when that
 *      declines the tick (None: a tick the Python estimator must take) the call stops here and returns
 *      (readings, None, None).
 *   3. With law an AttitudeLaw (the caller gives one only when FlightController.attitude_update is sure to
 *      take its compiled branch, see compiled_attitude_law), the law on the new estimate's euler and rates
 *      and target's roll, pitch, yaw, yaw_rate and thrust (vfc/_fastpath_api.h): the rotor speeds as a
 *      tuple, or None when the allocation saturates (the Python allocator's tick). law None: None.
 *
 * Each step computes in the order of the Python it replaces (setup.py builds with -std=c99: no fused
 * multiply-add), so a flight with this tick is the Python flight bit for bit (tests/unit/test_fused_tick.py).
 * The IMU's attributes are read by name at every call (as Imu.sample reads them), so a reconfigured IMU is
 * sampled as the Python would.
 *
 * Builds against CPython 3.10-3.13.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "_estimator_api.h"
#include "_fastpath_api.h"
#include "_kernel_api.h"

static const SimKernelAPI *kernel_api;
static const VfcEstimatorAPI *estimator_api;
static const VfcFastpathAPI *fastpath_api;

enum { N_NOISE_FREE, N_GYRO_BIAS, N_ACCEL_BIAS, N_CONFIG, N_GYRO_NOISE_STD, N_ACCEL_NOISE_STD, N_NOISE, N_ROWS,
       N_NEXT, N_EULER, N_RATES, N_ROLL, N_PITCH, N_YAW, N_YAW_RATE, N_THRUST, N_COUNT };
static const char *const name_text[N_COUNT] = {
    "noise_free", "gyro_bias", "accel_bias", "config", "gyro_noise_std", "accel_noise_std", "_noise", "_rows",
    "next", "euler", "rates", "roll", "pitch", "yaw", "yaw_rate", "thrust",
};
static PyObject *name[N_COUNT];

/* A real number as Python arithmetic would see it; a TypeError names it. */
static int to_double(PyObject *o, const char *what, double *out)
{
    if (PyFloat_CheckExact(o)) {
        *out = PyFloat_AS_DOUBLE(o);
        return 0;
    }
    *out = PyFloat_AsDouble(o);
    if (*out == -1.0 && PyErr_Occurred()) {
        if (PyErr_ExceptionMatches(PyExc_TypeError)) {
            PyErr_Format(PyExc_TypeError, "%s must be a real number, not %.100s", what, Py_TYPE(o)->tp_name);
        }
        return -1;
    }
    return 0;
}

/* The real attribute obj.<name[which]>. */
static int attr_double(PyObject *obj, int which, double *out)
{
    PyObject *o = PyObject_GetAttr(obj, name[which]);
    if (o == NULL) return -1;
    int rc = to_double(o, name_text[which], out);
    Py_DECREF(o);
    return rc;
}

/* Exactly n real numbers from a tuple or list (what the Python's indexing and unpacking take here). */
static int read_n(PyObject *seq, Py_ssize_t n, const char *what, double *out)
{
    PyObject *fast = PySequence_Fast(seq, "");
    if (fast == NULL) {
        PyErr_Format(PyExc_TypeError, "%s must be a sequence of %zd numbers, not %.100s", what, n,
                     Py_TYPE(seq)->tp_name);
        return -1;
    }
    int rc = 0;
    if (PySequence_Fast_GET_SIZE(fast) < n) {
        PyErr_Format(PyExc_ValueError, "%s must have %zd values, got %zd", what, n, PySequence_Fast_GET_SIZE(fast));
        rc = -1;
    }
    for (Py_ssize_t i = 0; i < n && rc == 0; i++) rc = to_double(PySequence_Fast_GET_ITEM(fast, i), what, &out[i]);
    Py_DECREF(fast);
    return rc;
}

static int attr_n(PyObject *obj, int which, Py_ssize_t n, double *out)
{
    PyObject *o = PyObject_GetAttr(obj, name[which]);
    if (o == NULL) return -1;
    int rc = read_n(o, n, name_text[which], out);
    Py_DECREF(o);
    return rc;
}

static PyObject *float_tuple(const double *v, Py_ssize_t n)
{
    PyObject *t = PyTuple_New(n);
    if (t == NULL) return NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *f = PyFloat_FromDouble(v[i]);
        if (f == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, i, f);
    }
    return t;
}

/* Whether cls is a class namedtuple made (typing.NamedTuple makes them so), its __new__ not overridden:
 * namedtuple's generated __new__, whose globals hold _tuple_new = tuple.__new__, only makes the tuple.
 * Remembered per class and version tag. */
static int plain_record_class(PyObject *cls)
{
    static struct { PyTypeObject *type; unsigned int version; } known[4];
    static int next;
    if (!PyType_Check(cls) || !PyType_IsSubtype((PyTypeObject *)cls, &PyTuple_Type)) return 0;
    PyTypeObject *tp = (PyTypeObject *)cls;
    const unsigned int version = (tp->tp_flags & Py_TPFLAGS_VALID_VERSION_TAG) ? tp->tp_version_tag : 0;
    for (int i = 0; i < 4; i++) {
        if (version != 0 && known[i].type == tp && known[i].version == version) return 1;
    }
    int ok = 0;
    PyObject *fn = PyObject_GetAttrString(cls, "__new__");
    PyObject *tuple_new = PyObject_GetAttrString((PyObject *)&PyTuple_Type, "__new__");
    if (fn != NULL && tuple_new != NULL && PyFunction_Check(fn)) {
        PyObject *made = PyDict_GetItemString(PyFunction_GetGlobals(fn), "_tuple_new");   /* borrowed */
        ok = made == tuple_new;
    }
    PyErr_Clear();
    Py_XDECREF(fn);
    Py_XDECREF(tuple_new);
    if (ok && version != 0) {
        known[next].type = tp;   /* compared by address only, together with its version tag */
        known[next].version = version;
        next = (next + 1) % 4;
    }
    return ok;
}

/* cls(*items) for a NamedTuple class (items: n new references, stolen even on failure): allocated and
 * filled as namedtuple's generated __new__ does (tuple.__new__(cls, items)) when plain_record_class; any
 * other class is called. */
static PyObject *make_record(PyObject *cls, PyObject **items, Py_ssize_t n)
{
    PyObject *obj = NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
        if (items[i] == NULL) goto done;
    }
    if (plain_record_class(cls)) {
        PyTypeObject *tp = (PyTypeObject *)cls;
        obj = tp->tp_alloc(tp, n);
        if (obj == NULL) goto done;
        for (Py_ssize_t i = 0; i < n; i++) {
            PyTuple_SET_ITEM(obj, i, items[i]);
            items[i] = NULL;
        }
    } else {
        obj = PyObject_Vectorcall(cls, items, n, NULL);
    }
done:
    for (Py_ssize_t i = 0; i < n; i++) Py_XDECREF(items[i]);
    return obj;
}

/* The IMU's next noise row (Imu.sample: rows.pop() if rows else self._noise.next()), a new reference. */
static PyObject *noise_row(PyObject *imu)
{
    PyObject *noise = PyObject_GetAttr(imu, name[N_NOISE]);
    if (noise == NULL) return NULL;
    PyObject *row = NULL, *rows = PyObject_GetAttr(noise, name[N_ROWS]);
    if (rows == NULL) goto done;
    if (!PyList_CheckExact(rows)) {
        PyErr_Format(PyExc_TypeError, "the IMU's noise rows must be a list, not %.100s", Py_TYPE(rows)->tp_name);
    } else if (PyList_GET_SIZE(rows) > 0) {
        const Py_ssize_t last = PyList_GET_SIZE(rows) - 1;
        row = Py_NewRef(PyList_GET_ITEM(rows, last));
        if (PyList_SetSlice(rows, last, last + 1, NULL) < 0) Py_CLEAR(row);
    } else {
        row = PyObject_CallMethodNoArgs(noise, name[N_NEXT]);
    }
done:
    Py_XDECREF(rows);
    Py_DECREF(noise);
    return row;
}

/* Imu.sample(quad, t) on the kernel's state, as an ImuSample of cls (a new reference). */
static PyObject *imu_sample(PyObject *kernel, PyObject *imu, PyObject *t, PyObject *cls)
{
    const double *s = kernel_api->state(kernel), *aux = kernel_api->aux(kernel);
    double g[3] = {s[10], s[11], s[12]}, a[3] = {aux[0], aux[1], aux[2]};
    PyObject *nf = PyObject_GetAttr(imu, name[N_NOISE_FREE]);
    if (nf == NULL) return NULL;
    const int noise_free = PyObject_IsTrue(nf);
    Py_DECREF(nf);
    if (noise_free < 0) return NULL;
    if (!noise_free) {
        double gb[3], ab[3], sg, sa, e[6];
        PyObject *config = NULL, *row = NULL;
        int rc = attr_n(imu, N_GYRO_BIAS, 3, gb) < 0 || attr_n(imu, N_ACCEL_BIAS, 3, ab) < 0
                 || (row = noise_row(imu)) == NULL || read_n(row, 6, "noise row", e) < 0
                 || (config = PyObject_GetAttr(imu, name[N_CONFIG])) == NULL
                 || attr_double(config, N_GYRO_NOISE_STD, &sg) < 0 || attr_double(config, N_ACCEL_NOISE_STD, &sa) < 0;
        Py_XDECREF(row);
        Py_XDECREF(config);
        if (rc) return NULL;
        for (int i = 0; i < 3; i++) {
            g[i] = g[i] + gb[i] + sg * e[i];        /* p + gb[0] + sg * e[0] */
            a[i] = a[i] + ab[i] + sa * e[3 + i];    /* fx + ab[0] + sa * e[3] */
        }
    }
    PyObject *items[3] = {Py_NewRef(t), float_tuple(g, 3), float_tuple(a, 3)};
    return make_record(cls, items, 3);
}

/* AttitudeLaw.rotor_speeds(est.euler, est.rates, target.roll, .pitch, .yaw, .yaw_rate, .thrust). */
static PyObject *law_commands(PyObject *law, PyObject *estimate, PyObject *target)
{
    double euler[3], nu[3], goal[5], w[4];
    if (attr_n(estimate, N_EULER, 3, euler) < 0 || attr_n(estimate, N_RATES, 3, nu) < 0) return NULL;
    for (int i = 0; i < 5; i++) {
        if (attr_double(target, N_ROLL + i, &goal[i]) < 0) return NULL;
    }
    if (!fastpath_api->eval(law, euler, nu, goal, w)) Py_RETURN_NONE;
    return float_tuple(w, 4);
}

static PyObject *py_imu_tick(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 11) {
        PyErr_Format(PyExc_TypeError, "imu_tick() takes 11 arguments (kernel, imu, tick, t, readings_class, "
                     "sample_class, est, dt, estimate_class, law, target), %zd given", nargs);
        return NULL;
    }
    PyObject *kernel = args[0], *imu = args[1], *tick = args[2], *t = args[3], *readings_cls = args[4],
             *sample_cls = args[5], *est = args[6], *estimate_cls = args[8], *law = args[9], *target = args[10];
    double dt;
    if (!PyObject_TypeCheck(kernel, kernel_api->type)) {
        PyErr_Format(PyExc_TypeError, "kernel must be a sim._kernel.Kernel, not %.100s", Py_TYPE(kernel)->tp_name);
        return NULL;
    }
    if (law != Py_None && !Py_IS_TYPE(law, fastpath_api->type)) {
        PyErr_Format(PyExc_TypeError, "law must be a vfc._fastpath.AttitudeLaw or None, not %.100s",
                     Py_TYPE(law)->tp_name);
        return NULL;
    }
    if (to_double(args[7], "dt", &dt) < 0) return NULL;
    PyObject *sample = imu_sample(kernel, imu, t, sample_cls);
    if (sample == NULL) return NULL;
    PyObject *readings_items[6] = {Py_NewRef(tick), Py_NewRef(t), Py_NewRef(sample), Py_NewRef(Py_None),
                                   Py_NewRef(Py_None), Py_NewRef(Py_None)};
    PyObject *readings = make_record(readings_cls, readings_items, 6);
    PyObject *estimate = NULL, *commands = NULL, *result = NULL;
    if (readings == NULL) goto done;
    estimate = estimator_api->update(est, PyTuple_GET_ITEM(sample, 1), PyTuple_GET_ITEM(sample, 2), Py_None,
                                     Py_None, Py_None, dt, estimate_cls);
    if (estimate == NULL) goto done;
    if (estimate == Py_None || law == Py_None) {
        commands = Py_NewRef(Py_None);
    } else if ((commands = law_commands(law, estimate, target)) == NULL) {
        goto done;
    }
    result = PyTuple_Pack(3, readings, estimate, commands);
done:
    Py_DECREF(sample);
    Py_XDECREF(readings);
    Py_XDECREF(estimate);
    Py_XDECREF(commands);
    return result;
}

static PyMethodDef module_methods[] = {
    {"imu_tick", (PyCFunction)(void (*)(void))py_imu_tick, METH_FASTCALL,
     "imu_tick(kernel, imu, tick, t, readings_class, sample_class, est, dt, estimate_class, law, target)\n"
     "-> (readings, estimate or None, rotor commands or None)\n\n"
     "An IMU-only controller tick's sensor sample, estimator update and compiled attitude law in one call\n"
     "(see the module source's header and vfc.sitl.simulation)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef tick_module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "vfc.sitl._tick",
    .m_doc = "The harness's IMU-only controller tick in one C call (see vfc.sitl.simulation).",
    .m_size = -1,
    .m_methods = module_methods,
};

/* The capsule's API if its version is the one this module was built against, else an ImportError. */
static const void *import_api(const char *capsule, int want)
{
    const int *api = PyCapsule_Import(capsule, 0);
    if (api != NULL && *api != want) {
        PyErr_Format(PyExc_ImportError, "%s has version %d, vfc.sitl._tick needs %d (rebuild the extensions)",
                     capsule, *api, want);
        return NULL;
    }
    return api;
}

PyMODINIT_FUNC PyInit__tick(void)
{
    for (int i = 0; i < N_COUNT; i++) {
        if (name[i] == NULL && (name[i] = PyUnicode_InternFromString(name_text[i])) == NULL) return NULL;
    }
    if ((kernel_api = import_api(SIM_KERNEL_API_NAME, SIM_KERNEL_API_VERSION)) == NULL
        || (estimator_api = import_api(VFC_ESTIMATOR_API_NAME, VFC_ESTIMATOR_API_VERSION)) == NULL
        || (fastpath_api = import_api(VFC_FASTPATH_API_NAME, VFC_FASTPATH_API_VERSION)) == NULL) {
        return NULL;
    }
    return PyModule_Create(&tick_module);
}
