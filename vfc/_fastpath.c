/* vfc._fastpath: the attitude loop's compiled fast path, the same laws as vfc/control/attitude.py and the
 * unsaturated branch of vfc/control/allocation.py in C.
 *
 * One extension type, AttitudeLaw, built once per controller configuration from the gains, the inertia,
 * the allocator's inverse mixing matrix and its limits. Its method rotor_speeds() evaluates, in the order
 * the Python reference does:
 *
 *   Euler-angle rates        eta' = W^-1 nu                                     Luukkonen eq. (4)
 *   attitude PD torques      tau = (K_D (eta_d' - eta') + K_P (eta_d - eta)) I  Luukkonen eq. (23)
 *                            (yaw error wrapped to [-pi, pi) as sim.rotation.wrap_pi, Python's float %)
 *   allocation               w^2 = M^-1 (T, tau)                                Luukkonen eq. (24)
 *
 * and returns the four rotor speeds sqrt(w_i^2), or None when the allocation would saturate: a roll/pitch
 * or yaw part that is not finite, or a rotor outside [lo, hi]. None is exactly when Allocator.allocate
 * reports rp_scale or yaw_scale < 1; the caller then runs the Python allocator, whose saturation by
 * priority stays the one implementation. The thrust is clamped to the allocator's thrust range (a
 * non-finite thrust becomes the lowest) as Allocator.allocate does.
 *
 * Every expression is written in the order Python evaluates it (a * b * c is (a * b) * c, a + b + c is
 * (a + b) + c), and setup.py builds with -std=c99, under which GCC does not contract a * b + c into a fused
 * multiply-add; sin, cos, fmod and sqrt are the libm functions Python's math module calls. So the results
 * are the Python reference's to the last bit on the machines tested (tests/unit/test_fastpath.py holds them
 * to 1e-12 relative).
 *
 * Builds against CPython 3.10-3.13 (limited to API present in all four).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

#include "_fastpath_api.h"

typedef struct {
    PyObject_HEAD
    double kp[3], kd[3], inertia[3];   /* eq. (23) gains [1/s^2], [1/s] and (Ixx, Iyy, Izz) [kg m^2] */
    double inv[4][4];                  /* M^-1: (T, tau_x, tau_y, tau_z) -> w_i^2, eq. (24) */
    double lo, hi;                     /* rotor speed range, squared [(rad/s)^2] */
    double t_min, t_max;               /* thrust range the allocator clamps to [N] */
} LawObject;

/* ---------------------------------------------------------------------------------------------------------
 * The laws (mirror vfc/control/attitude.py and Allocator.allocate line by line).
 */

/* Python's float a % b (CPython float_rem): the remainder takes the sign of b. */
static inline double python_mod(double a, double b)
{
    double mod = fmod(a, b);
    if (mod) {
        if ((b < 0) != (mod < 0)) mod += b;
    } else {
        mod = copysign(0.0, b);
    }
    return mod;
}

/* sim.rotation.wrap_pi: (angle + pi) % (2 pi) - pi. */
static inline double wrap_pi(double angle)
{
    return python_mod(angle + Py_MATH_PI, 2.0 * Py_MATH_PI) - Py_MATH_PI;
}

/* euler_rates + attitude_torques + the unsaturated Allocator.allocate. target = (roll, pitch, yaw, yaw_rate,
 * thrust). Writes the rotor speeds and returns 1, or returns 0 when the allocation would saturate. */
static int law_eval(const LawObject *L, const double *euler, const double *nu, const double *target,
                    double *speeds)
{
    /* euler_rates(roll, pitch, p, q, r), eq. (4) */
    const double p = nu[0], q = nu[1], r = nu[2];
    const double sf = sin(euler[0]), cf = cos(euler[0]);
    double ct = cos(euler[1]);
    if (fabs(ct) < 1e-6) ct = copysign(1e-6, ct);
    const double tt = sin(euler[1]) / ct;
    const double rate0 = p + sf * tt * q + cf * tt * r;
    const double rate1 = cf * q - sf * r;
    const double rate2 = (sf * q + cf * r) / ct;

    /* attitude_torques with target_rates = (0, 0, yaw_rate), eq. (23) */
    const double e_roll = target[0] - euler[0];
    const double e_pitch = target[1] - euler[1];
    const double e_yaw = wrap_pi(target[2] - euler[2]);
    const double tau_x = (L->kd[0] * (0.0 - rate0) + L->kp[0] * e_roll) * L->inertia[0];
    const double tau_y = (L->kd[1] * (0.0 - rate1) + L->kp[1] * e_pitch) * L->inertia[1];
    const double tau_z = (L->kd[2] * (target[3] - rate2) + L->kp[2] * e_yaw) * L->inertia[2];

    /* Allocator.allocate, eq. (24), up to its saturation test */
    const double t_min = L->t_min, t_max = L->t_max;
    double thrust = target[4];
    if (!isfinite(thrust)) thrust = t_min;
    thrust = thrust < t_min ? t_min : (thrust > t_max ? t_max : thrust);
    double base[4], rp[4], yaw[4];
    for (int i = 0; i < 4; i++) {
        base[i] = L->inv[i][0] * thrust;
        rp[i] = L->inv[i][1] * tau_x + L->inv[i][2] * tau_y;
        yaw[i] = L->inv[i][3] * tau_z;
    }
    if (!isfinite(rp[0] + rp[1] + rp[2] + rp[3]) || !isfinite(yaw[0] + yaw[1] + yaw[2] + yaw[3])) return 0;
    double full[4];
    for (int i = 0; i < 4; i++) {
        full[i] = base[i] + rp[i] + yaw[i];
        if (!(L->lo <= full[i] && full[i] <= L->hi)) return 0;
    }
    for (int i = 0; i < 4; i++) speeds[i] = sqrt(full[i]);
    return 1;
}

/* ---------------------------------------------------------------------------------------------------------
 * Argument handling.
 */

/* A real-number argument (exact floats take the fast path); a TypeError names the argument. */
static inline int as_double(PyObject *o, const char *name, double *out)
{
    if (PyFloat_CheckExact(o)) {
        *out = PyFloat_AS_DOUBLE(o);
        return 0;
    }
    *out = PyFloat_AsDouble(o);
    if (*out == -1.0 && PyErr_Occurred()) {
        if (!PyErr_ExceptionMatches(PyExc_TypeError)) return -1;
        PyErr_Format(PyExc_TypeError, "%s must be a real number, not %.100s", name, Py_TYPE(o)->tp_name);
        return -1;
    }
    return 0;
}

/* Exactly `size` real numbers from a sequence (a tuple takes the fast path); errors name the field. */
static int read_vector(PyObject *seq, Py_ssize_t size, const char *name, double *out)
{
    PyObject *fast = PyTuple_CheckExact(seq) ? (Py_INCREF(seq), seq) : PySequence_Fast(seq, "");
    if (fast == NULL) {
        PyErr_Format(PyExc_TypeError, "%s must be a sequence of %zd numbers, not %.100s", name, size,
                     Py_TYPE(seq)->tp_name);
        return -1;
    }
    Py_ssize_t len = PySequence_Fast_GET_SIZE(fast);
    if (len != size) {
        PyErr_Format(PyExc_ValueError, "%s must have %zd values, got %zd", name, size, len);
        Py_DECREF(fast);
        return -1;
    }
    PyObject **items = PySequence_Fast_ITEMS(fast);
    for (Py_ssize_t i = 0; i < size; i++) {
        PyObject *o = items[i];
        if (PyFloat_CheckExact(o)) {
            out[i] = PyFloat_AS_DOUBLE(o);
            continue;
        }
        out[i] = PyFloat_AsDouble(o);
        if (out[i] == -1.0 && PyErr_Occurred()) {
            if (PyErr_ExceptionMatches(PyExc_TypeError)) {
                PyErr_Format(PyExc_TypeError, "%s[%zd] must be a real number, not %.100s", name, i,
                             Py_TYPE(o)->tp_name);
            }
            Py_DECREF(fast);
            return -1;
        }
    }
    Py_DECREF(fast);
    return 0;
}

/* ---------------------------------------------------------------------------------------------------------
 * The AttitudeLaw type.
 */

static int Law_init(LawObject *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"kp", "kd", "inertia", "inverse", "lo", "hi", "thrust_min", "thrust_max", NULL};
    PyObject *kp, *kd, *inertia, *inverse;
    LawObject v;   /* filled completely before anything is copied into self */
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOOdddd:AttitudeLaw", kwlist, &kp, &kd, &inertia,
                                     &inverse, &v.lo, &v.hi, &v.t_min, &v.t_max)) {
        return -1;
    }
    if (read_vector(kp, 3, "kp", v.kp) < 0 || read_vector(kd, 3, "kd", v.kd) < 0
        || read_vector(inertia, 3, "inertia", v.inertia) < 0) {
        return -1;
    }
    PyObject *rows = PySequence_Fast(inverse, "");
    if (rows == NULL) {
        PyErr_Format(PyExc_TypeError, "inverse must be a 4x4 sequence of rows, not %.100s",
                     Py_TYPE(inverse)->tp_name);
        return -1;
    }
    if (PySequence_Fast_GET_SIZE(rows) != 4) {
        PyErr_Format(PyExc_ValueError, "inverse must have 4 rows, got %zd", PySequence_Fast_GET_SIZE(rows));
        Py_DECREF(rows);
        return -1;
    }
    static const char *const row_names[4] = {"inverse[0]", "inverse[1]", "inverse[2]", "inverse[3]"};
    for (int i = 0; i < 4; i++) {
        if (read_vector(PySequence_Fast_GET_ITEM(rows, i), 4, row_names[i], v.inv[i]) < 0) {
            Py_DECREF(rows);
            return -1;
        }
    }
    Py_DECREF(rows);
    for (int i = 0; i < 3; i++) {
        if (!isfinite(v.kp[i]) || !isfinite(v.kd[i]) || !isfinite(v.inertia[i])) {
            PyErr_Format(PyExc_ValueError, "kp, kd and inertia must be finite (axis %d)", i);
            return -1;
        }
    }
    for (int i = 0; i < 16; i++) {
        if (!isfinite(v.inv[i / 4][i % 4])) {
            PyErr_Format(PyExc_ValueError, "inverse[%d][%d] must be finite", i / 4, i % 4);
            return -1;
        }
    }
    if (!(isfinite(v.hi) && 0.0 <= v.lo && v.lo < v.hi)) {
        PyErr_SetString(PyExc_ValueError, "need 0 <= lo < hi (finite rotor speeds squared)");
        return -1;
    }
    if (!(isfinite(v.t_max) && isfinite(v.t_min) && v.t_min <= v.t_max)) {
        PyErr_SetString(PyExc_ValueError, "need finite thrust_min <= thrust_max");
        return -1;
    }
    memcpy(self->kp, v.kp, sizeof v.kp);
    memcpy(self->kd, v.kd, sizeof v.kd);
    memcpy(self->inertia, v.inertia, sizeof v.inertia);
    memcpy(self->inv, v.inv, sizeof v.inv);
    self->lo = v.lo;
    self->hi = v.hi;
    self->t_min = v.t_min;
    self->t_max = v.t_max;
    return 0;
}

static PyObject *Law_rotor_speeds(LawObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    static const char *const names[] = {"roll", "pitch", "yaw", "yaw_rate", "thrust"};
    double euler[3], nu[3], target[5], w[4];
    if (nargs != 7) {
        PyErr_Format(PyExc_TypeError, "rotor_speeds() takes 7 positional arguments (euler, rates, roll, pitch, "
                     "yaw, yaw_rate, thrust), %zd given", nargs);
        return NULL;
    }
    if (read_vector(args[0], 3, "euler", euler) < 0 || read_vector(args[1], 3, "rates", nu) < 0) return NULL;
    for (int i = 0; i < 5; i++) {
        if (as_double(args[2 + i], names[i], &target[i]) < 0) return NULL;
    }
    if (!law_eval(self, euler, nu, target, w)) Py_RETURN_NONE;
    PyObject *t = PyTuple_New(4);
    if (t == NULL) return NULL;
    for (int i = 0; i < 4; i++) {
        PyObject *f = PyFloat_FromDouble(w[i]);
        if (f == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, i, f);
    }
    return t;
}

static PyMethodDef Law_methods[] = {
    {"rotor_speeds", (PyCFunction)(void (*)(void))Law_rotor_speeds, METH_FASTCALL,
     "rotor_speeds(euler, rates, roll, pitch, yaw, yaw_rate, thrust) -> (w1, w2, w3, w4) or None\n\n"
     "Euler-angle rates (Luukkonen eq. (4)), attitude PD torques (eq. (23)) and the allocation (eq. (24))\n"
     "for the estimate's ZYX angles [rad] and FLU body rates [rad/s] and the target angles [rad], yaw rate\n"
     "[rad/s] and thrust [N]: the rotor speeds [rad/s], or None when the allocation would saturate."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject LawType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "vfc._fastpath.AttitudeLaw",
    .tp_doc = "AttitudeLaw(kp, kd, inertia, inverse, lo, hi, thrust_min, thrust_max): the attitude PD law\n"
              "(Luukkonen eq. (4), (23)) and the unsaturated allocation (eq. (24)) for one configuration.",
    .tp_basicsize = sizeof(LawObject),
    .tp_itemsize = 0,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Law_init,
    .tp_methods = Law_methods,
};

/* ---------------------------------------------------------------------------------------------------------
 * The C API for other extensions (vfc/_fastpath_api.h).
 */
static int api_eval(PyObject *law, const double *euler, const double *nu, const double *target, double *speeds)
{
    return law_eval((const LawObject *)law, euler, nu, target, speeds);
}

static VfcFastpathAPI fastpath_api = {VFC_FASTPATH_API_VERSION, &LawType, api_eval};

static struct PyModuleDef fastpath_module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "vfc._fastpath",
    .m_doc = "Compiled fast path of the 400 Hz attitude loop (see vfc.control.fastpath).",
    .m_size = -1,
};

PyMODINIT_FUNC PyInit__fastpath(void)
{
    if (PyType_Ready(&LawType) < 0) return NULL;
    PyObject *m = PyModule_Create(&fastpath_module);
    if (m == NULL) return NULL;
    PyObject *capsule = PyCapsule_New(&fastpath_api, VFC_FASTPATH_API_NAME, NULL);
    if (capsule == NULL || PyModule_AddObjectRef(m, "AttitudeLaw", (PyObject *)&LawType) < 0
        || PyModule_AddObjectRef(m, "_C_API", capsule) < 0) {
        Py_XDECREF(capsule);
        Py_DECREF(m);
        return NULL;
    }
    Py_DECREF(capsule);
    return m;
}
