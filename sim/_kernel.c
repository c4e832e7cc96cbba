/* sim._kernel: the compiled physics kernel, the same equations as sim/dynamics.py in C.
 *
 * One extension type, Kernel, with exactly the interface and semantics of sim.dynamics.PyKernel: the
 * 17-float state, the packed 37-float parameter vector and the 7 auxiliary outputs laid out as in
 * sim/dynamics.py (STATE_SIZE, P_*, AUX_*), and step() running n RK4 substeps with the motor clamp and lag,
 * the lift-off check and the ground contact, then the specific force into aux.
 *
 * Every expression is written in the order PyKernel evaluates it (Python's a * b * c is (a * b) * c), and
 * setup.py builds with -std=c99, under which GCC does not contract a * b + c into a fused multiply-add, so
 * both kernels round alike. The one difference is Python's x ** 2, which calls libm pow() (within 0.52 ulp,
 * not correctly rounded: about 1 in 1000 results differs from x * x in the last bit); here it is x * x.
 * tests/unit/test_kernel.py holds the two kernels to 1e-12 relative over seconds of flight.
 *
 * Equations (Luukkonen 2011 numbering), as in sim/dynamics.py:
 *   rotor thrust and torque          f_i = k w_i^2, tau_Mi = b w_i^2                       eq. (6)-(8)
 *   translation with drag            m xi'' = -m g e_z + R T_B - A (xi' - wind)            eq. (10), (21)
 *   rotation with gyroscopic term    I nu' = -nu x (I nu) - I_r (nu x e_z) w_Gamma + tau   eq. (11)
 *   attitude kinematics              q' = q (x) (0, nu) / 2
 *   motors (not in the papers)       w_i' = (clamp(w_cmd_i) - w_i) / tau_motor
 *
 * The module also has battery_step(battery, rotor_speeds, torque_coefficient, dt): sim.battery's Battery.step
 * past its argument checks in the same way (tests/unit/test_battery.py holds it to the Python's with ==).
 *
 * Builds against CPython 3.10-3.13 (limited to API present in all four).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

#include "_kernel_api.h"

/* Layout shared with sim/dynamics.py; the tests check these against the Python names. */
#define STATE_SIZE 17
#define PARAM_SIZE 37
#define AUX_SIZE 7

#define P_MASS 0
#define P_GRAVITY 1
#define P_IXX 2
#define P_IYY 3
#define P_IZZ 4
#define P_IR 5
#define P_AX 6
#define P_AY 7
#define P_AZ 8
#define P_KF 9
#define P_KM 10
#define P_WMIN 11
#define P_WMAX 12
#define P_TAU 13
#define P_ROTOR_X 14
#define P_ROTOR_Y 18
#define P_SPIN 22
#define P_EFFICIENCY 26
#define P_GROUND 30
#define P_GROUND_Z 31
#define P_CRASH_SPEED 32
#define P_CRASH_TILT 33
#define P_WIND 34

#define AUX_SPECIFIC_FORCE 0
#define AUX_ON_GROUND 3
#define AUX_CRASHED 4
#define AUX_TOUCHDOWN_SPEED 5
#define AUX_TOUCHDOWNS 6

typedef struct {
    PyObject_HEAD
    double s[STATE_SIZE];
    double P[PARAM_SIZE];
    double aux[AUX_SIZE];
} KernelObject;

/* ---------------------------------------------------------------------------------------------------------
 * The physics (mirrors sim/dynamics.py line by line).
 */

/* Python's min(max(c, lo), hi), NaN included: max keeps c unless lo > c, min keeps that unless hi < it. */
static inline double clamp_like_python(double c, double lo, double hi)
{
    if (lo > c) c = lo;
    if (hi < c) c = hi;
    return c;
}

/* dynamics.derivative with the rotor commands already clamped to [P_WMIN, P_WMAX] (the clamp depends only
 * on the command and the parameters, so doing it once per step() gives the same values). */
static void derivative(const double *s, const double *cmd, const double *P, double *d)
{
    const double vx = s[3], vy = s[4], vz = s[5];
    const double qw = s[6], qx = s[7], qy = s[8], qz = s[9];
    const double p = s[10], q = s[11], r = s[12];
    const double kf = P[P_KF], km = P[P_KM], tau_m = P[P_TAU];
    double thrust = 0.0, tau_x = 0.0, tau_y = 0.0, tau_z = 0.0, w_gamma = 0.0;
    for (int i = 0; i < 4; i++) {
        const double w = s[13 + i];
        const double f = kf * P[P_EFFICIENCY + i] * w * w;
        thrust += f;
        tau_x += P[P_ROTOR_Y + i] * f;
        tau_y -= P[P_ROTOR_X + i] * f;
        tau_z -= P[P_SPIN + i] * km * P[P_EFFICIENCY + i] * w * w;
        w_gamma += P[P_SPIN + i] * w;
        d[13 + i] = tau_m > 0.0 ? (cmd[i] - w) / tau_m : 0.0;
    }
    const double ir = P[P_IR];
    tau_x -= ir * q * w_gamma;   /* gyroscopic term -I_r (nu x e_z) w_Gamma, eq. (11) */
    tau_y += ir * p * w_gamma;
    /* Third column of R (body z axis in the world frame), eq. (3) from the quaternion. */
    const double r13 = 2.0 * (qx * qz + qw * qy);
    const double r23 = 2.0 * (qy * qz - qw * qx);
    const double r33 = 1.0 - 2.0 * (qx * qx + qy * qy);
    const double m = P[P_MASS];
    const double ixx = P[P_IXX], iyy = P[P_IYY], izz = P[P_IZZ];
    d[0] = vx;
    d[1] = vy;
    d[2] = vz;
    d[3] = (thrust * r13 - P[P_AX] * (vx - P[P_WIND])) / m;
    d[4] = (thrust * r23 - P[P_AY] * (vy - P[P_WIND + 1])) / m;
    d[5] = (thrust * r33 - P[P_AZ] * (vz - P[P_WIND + 2])) / m - P[P_GRAVITY];
    d[6] = 0.5 * (-qx * p - qy * q - qz * r);
    d[7] = 0.5 * (qw * p + qy * r - qz * q);
    d[8] = 0.5 * (qw * q + qz * p - qx * r);
    d[9] = 0.5 * (qw * r + qx * q - qy * p);
    d[10] = ((iyy - izz) * q * r + tau_x) / ixx;
    d[11] = ((izz - ixx) * p * r + tau_y) / iyy;
    d[12] = ((ixx - iyy) * p * q + tau_z) / izz;
}

/* dynamics.rk4_step in place: classic RK4 over h, quaternion renormalised. */
static void rk4_step(double *s, const double *cmd, const double *P, double h)
{
    double k1[STATE_SIZE], k2[STATE_SIZE], k3[STATE_SIZE], k4[STATE_SIZE], t[STATE_SIZE];
    const double hh = 0.5 * h;
    int j;
    derivative(s, cmd, P, k1);
    for (j = 0; j < STATE_SIZE; j++) t[j] = s[j] + hh * k1[j];
    derivative(t, cmd, P, k2);
    for (j = 0; j < STATE_SIZE; j++) t[j] = s[j] + hh * k2[j];
    derivative(t, cmd, P, k3);
    for (j = 0; j < STATE_SIZE; j++) t[j] = s[j] + h * k3[j];
    derivative(t, cmd, P, k4);
    const double h6 = h / 6.0;
    for (j = 0; j < STATE_SIZE; j++) s[j] = s[j] + h6 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
    const double n = sqrt(s[6] * s[6] + s[7] * s[7] + s[8] * s[8] + s[9] * s[9]);
    s[6] /= n;
    s[7] /= n;
    s[8] /= n;
    s[9] /= n;
}

/* dynamics.specific_force into aux[0..2]: what an ideal accelerometer reads, body frame. */
static void specific_force(const double *s, const double *P, int held, double *out)
{
    const double qw = s[6], qx = s[7], qy = s[8], qz = s[9];
    /* Rows of R^T are the columns of R. */
    const double c1[3] = {1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy + qw * qz), 2.0 * (qx * qz - qw * qy)};
    const double c2[3] = {2.0 * (qx * qy - qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz + qw * qx)};
    const double c3[3] = {2.0 * (qx * qz + qw * qy), 2.0 * (qy * qz - qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy)};
    if (held) {
        const double g = P[P_GRAVITY];
        out[0] = c1[2] * g;
        out[1] = c2[2] * g;
        out[2] = c3[2] * g;
        return;
    }
    const double m = P[P_MASS];
    const double fx = -P[P_AX] * (s[3] - P[P_WIND]) / m;
    const double fy = -P[P_AY] * (s[4] - P[P_WIND + 1]) / m;
    const double fz = -P[P_AZ] * (s[5] - P[P_WIND + 2]) / m;
    double thrust = 0.0;
    for (int i = 0; i < 4; i++) {
        const double w = s[13 + i];
        thrust += P[P_KF] * P[P_EFFICIENCY + i] * w * w;
    }
    out[0] = c1[0] * fx + c1[1] * fy + c1[2] * fz;
    out[1] = c2[0] * fx + c2[1] * fy + c2[2] * fz;
    out[2] = c3[0] * fx + c3[1] * fy + c3[2] * fz + thrust / m;
}

/* PyKernel._ground_contact: touchdown bookkeeping, then rest on the plane level with yaw kept. */
static void ground_contact(double *s, const double *P, double *aux)
{
    if (aux[AUX_ON_GROUND] < 0.5) {
        if (s[2] > P[P_GROUND_Z]) return;
        const double speed = sqrt(s[3] * s[3] + s[4] * s[4] + s[5] * s[5]);
        const double r33 = 1.0 - 2.0 * (s[7] * s[7] + s[8] * s[8]);
        double c = r33 < 1.0 ? r33 : 1.0;   /* max(-1.0, min(1.0, r33)) */
        c = c > -1.0 ? c : -1.0;
        const double tilt = acos(c);
        aux[AUX_TOUCHDOWN_SPEED] = speed;
        aux[AUX_TOUCHDOWNS] += 1.0;
        if (speed > P[P_CRASH_SPEED] || tilt > P[P_CRASH_TILT]) aux[AUX_CRASHED] = 1.0;
        aux[AUX_ON_GROUND] = 1.0;
    }
    s[2] = P[P_GROUND_Z];
    s[3] = s[4] = s[5] = 0.0;
    s[10] = s[11] = s[12] = 0.0;
    /* dynamics._level_keep_yaw */
    const double qw = s[6], qx = s[7], qy = s[8], qz = s[9];
    const double yaw = atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz));
    s[6] = cos(0.5 * yaw);
    s[7] = 0.0;
    s[8] = 0.0;
    s[9] = sin(0.5 * yaw);
}

/* PyKernel.step on plain arrays. */
static void kernel_step(KernelObject *k, const double *cmd_raw, long n, double h)
{
    double *s = k->s, *aux = k->aux;
    const double *P = k->P;
    double cmd[4];
    for (int i = 0; i < 4; i++) cmd[i] = clamp_like_python(cmd_raw[i], P[P_WMIN], P[P_WMAX]);
    if (P[P_TAU] <= 0.0) {
        for (int i = 0; i < 4; i++) s[13 + i] = cmd[i];
    }
    const int ground = P[P_GROUND] > 0.5;
    for (long step = 0; step < n; step++) {
        if (aux[AUX_ON_GROUND] > 0.5 && aux[AUX_CRASHED] < 0.5) {
            double thrust = 0.0;
            for (int i = 0; i < 4; i++) thrust += P[P_KF] * P[P_EFFICIENCY + i] * (s[13 + i] * s[13 + i]);
            if (thrust > P[P_MASS] * P[P_GRAVITY]) aux[AUX_ON_GROUND] = 0.0;
        }
        /* A vehicle resting on the ground does not slide (drag from the wind acts within a step). */
        const int resting = aux[AUX_ON_GROUND] > 0.5;
        const double x0 = s[0], y0 = s[1];
        rk4_step(s, cmd, P, h);
        if (ground) {
            ground_contact(s, P, aux);
            if (resting && aux[AUX_ON_GROUND] > 0.5) {
                s[0] = x0;
                s[1] = y0;
            }
        }
    }
    specific_force(s, P, aux[AUX_ON_GROUND] > 0.5, aux + AUX_SPECIFIC_FORCE);
}

/* ---------------------------------------------------------------------------------------------------------
 * Argument handling.
 */

/* Arrange FASTCALL positional and keyword arguments into out[0..n) by parameter name. */
static int gather_args(const char *fname, PyObject *const *args, Py_ssize_t nargs, PyObject *kwnames,
                       const char *const *names, Py_ssize_t n, PyObject **out)
{
    Py_ssize_t i, j;
    if (nargs > n) {
        PyErr_Format(PyExc_TypeError, "%s() takes %zd arguments (%zd given)", fname, n, nargs);
        return -1;
    }
    for (i = 0; i < n; i++) out[i] = i < nargs ? args[i] : NULL;
    if (kwnames != NULL) {
        for (i = 0; i < PyTuple_GET_SIZE(kwnames); i++) {
            PyObject *key = PyTuple_GET_ITEM(kwnames, i);
            for (j = 0; j < n; j++) {
                if (PyUnicode_CompareWithASCIIString(key, names[j]) == 0) break;
            }
            if (j == n) {
                PyErr_Format(PyExc_TypeError, "%s() got an unexpected keyword argument '%U'", fname, key);
                return -1;
            }
            if (out[j] != NULL) {
                PyErr_Format(PyExc_TypeError, "%s() got multiple values for argument '%s'", fname, names[j]);
                return -1;
            }
            out[j] = args[nargs + i];
        }
    }
    for (i = 0; i < n; i++) {
        if (out[i] == NULL) {
            PyErr_Format(PyExc_TypeError, "%s() missing required argument '%s' (pos %zd)", fname, names[i],
                         i + 1);
            return -1;
        }
    }
    return 0;
}

/* A float argument; exact floats take the fast path. */
static inline int as_double(PyObject *o, const char *fname, const char *name, double *out)
{
    if (PyFloat_CheckExact(o)) {
        *out = PyFloat_AS_DOUBLE(o);
        return 0;
    }
    *out = PyFloat_AsDouble(o);
    if (*out == -1.0 && PyErr_Occurred()) {
        if (!PyErr_ExceptionMatches(PyExc_TypeError)) return -1;
        PyErr_Format(PyExc_TypeError, "%s(): %s must be a real number, not %.100s", fname, name,
                     Py_TYPE(o)->tp_name);
        return -1;
    }
    return 0;
}

/* Copy a sequence of exactly `size` numbers into out (nothing is written unless all of them convert). */
static int read_vector(PyObject *seq, Py_ssize_t size, const char *what, double *out)
{
    double tmp[PARAM_SIZE];
    PyObject *fast = PySequence_Fast(seq, "");
    if (fast == NULL) {
        PyErr_Format(PyExc_TypeError, "%s must be a sequence of %zd floats, not %.100s", what, size,
                     Py_TYPE(seq)->tp_name);
        return -1;
    }
    Py_ssize_t len = PySequence_Fast_GET_SIZE(fast);
    if (len != size) {
        PyErr_Format(PyExc_ValueError, "%s must have %zd values, got %zd", what, size, len);
        Py_DECREF(fast);
        return -1;
    }
    PyObject **items = PySequence_Fast_ITEMS(fast);
    for (Py_ssize_t i = 0; i < size; i++) {
        tmp[i] = PyFloat_AsDouble(items[i]);
        if (tmp[i] == -1.0 && PyErr_Occurred()) {
            if (!PyErr_ExceptionMatches(PyExc_TypeError)) {
                Py_DECREF(fast);
                return -1;
            }
            PyErr_Format(PyExc_TypeError, "%s[%zd] must be a real number, not %.100s", what, i,
                         Py_TYPE(items[i])->tp_name);
            Py_DECREF(fast);
            return -1;
        }
    }
    Py_DECREF(fast);
    memcpy(out, tmp, (size_t)size * sizeof(double));
    return 0;
}

/* An index argument in [0, size). */
static int as_index(PyObject *o, const char *fname, Py_ssize_t size, Py_ssize_t *out)
{
    if (!PyIndex_Check(o)) {
        PyErr_Format(PyExc_TypeError, "%s(): index must be an integer, not %.100s", fname, Py_TYPE(o)->tp_name);
        return -1;
    }
    Py_ssize_t i = PyNumber_AsSsize_t(o, NULL);   /* saturates instead of overflowing */
    if (i == -1 && PyErr_Occurred()) return -1;
    if (i < 0 || i >= size) {
        PyErr_Format(PyExc_IndexError, "%s(): index must be 0..%zd, got %zd", fname, size - 1, i);
        return -1;
    }
    *out = i;
    return 0;
}

static PyObject *tuple_of(const double *v, Py_ssize_t size)
{
    PyObject *t = PyTuple_New(size);
    if (t == NULL) return NULL;
    for (Py_ssize_t i = 0; i < size; i++) {
        PyObject *f = PyFloat_FromDouble(v[i]);
        if (f == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, i, f);
    }
    return t;
}

/* ---------------------------------------------------------------------------------------------------------
 * The Kernel type.
 */

static int Kernel_init(KernelObject *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"params", "state", NULL};
    PyObject *params, *state;
    double P[PARAM_SIZE], s[STATE_SIZE];
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OO:Kernel", kwlist, &params, &state)) return -1;
    if (read_vector(params, PARAM_SIZE, "params", P) < 0) return -1;
    if (read_vector(state, STATE_SIZE, "state", s) < 0) return -1;
    memcpy(self->P, P, sizeof P);
    memcpy(self->s, s, sizeof s);
    memset(self->aux, 0, sizeof self->aux);
    self->aux[AUX_SPECIFIC_FORCE + 2] = P[P_GRAVITY];
    return 0;
}

static PyObject *Kernel_get_state(KernelObject *self, PyObject *Py_UNUSED(ignored))
{
    return tuple_of(self->s, STATE_SIZE);
}

static PyObject *Kernel_get_aux(KernelObject *self, PyObject *Py_UNUSED(ignored))
{
    return tuple_of(self->aux, AUX_SIZE);
}

static PyObject *Kernel_get_params(KernelObject *self, PyObject *Py_UNUSED(ignored))
{
    return tuple_of(self->P, PARAM_SIZE);
}

static PyObject *Kernel_set_state(KernelObject *self, PyObject *const *args, Py_ssize_t nargs,
                                  PyObject *kwnames)
{
    static const char *const names[] = {"state"};
    PyObject *a[1];
    if (gather_args("set_state", args, nargs, kwnames, names, 1, a) < 0) return NULL;
    if (read_vector(a[0], STATE_SIZE, "state", self->s) < 0) return NULL;
    Py_RETURN_NONE;
}

/* set_aux(index, value) and set_param(index, value): one slot of an array. */
static PyObject *set_slot(const char *fname, double *array, Py_ssize_t size, PyObject *const *args,
                          Py_ssize_t nargs, PyObject *kwnames)
{
    static const char *const names[] = {"index", "value"};
    PyObject *a[2];
    Py_ssize_t i;
    double v;
    if (gather_args(fname, args, nargs, kwnames, names, 2, a) < 0) return NULL;
    if (as_index(a[0], fname, size, &i) < 0) return NULL;
    if (as_double(a[1], fname, "value", &v) < 0) return NULL;
    array[i] = v;
    Py_RETURN_NONE;
}

static PyObject *Kernel_set_aux(KernelObject *self, PyObject *const *args, Py_ssize_t nargs, PyObject *kwnames)
{
    return set_slot("set_aux", self->aux, AUX_SIZE, args, nargs, kwnames);
}

static PyObject *Kernel_set_param(KernelObject *self, PyObject *const *args, Py_ssize_t nargs,
                                  PyObject *kwnames)
{
    return set_slot("set_param", self->P, PARAM_SIZE, args, nargs, kwnames);
}

static PyObject *Kernel_step(KernelObject *self, PyObject *const *args, Py_ssize_t nargs, PyObject *kwnames)
{
    static const char *const names[] = {"c0", "c1", "c2", "c3", "n", "h"};
    PyObject *gathered[6];
    PyObject *const *a = args;
    double cmd[4], h;
    long n;
    if (nargs != 6 || kwnames != NULL) {   /* the hot path is six positional arguments */
        if (gather_args("step", args, nargs, kwnames, names, 6, gathered) < 0) return NULL;
        a = gathered;
    }
    for (int i = 0; i < 4; i++) {
        if (as_double(a[i], "step", names[i], &cmd[i]) < 0) return NULL;
    }
    if (as_double(a[5], "step", "h", &h) < 0) return NULL;
    if (PyLong_CheckExact(a[4])) {
        n = PyLong_AsLong(a[4]);
    } else if (PyIndex_Check(a[4])) {
        PyObject *as_int = PyNumber_Index(a[4]);
        if (as_int == NULL) return NULL;
        n = PyLong_AsLong(as_int);
        Py_DECREF(as_int);
    } else {
        PyErr_Format(PyExc_TypeError, "step(): n must be an integer, not %.100s", Py_TYPE(a[4])->tp_name);
        return NULL;
    }
    if (n == -1 && PyErr_Occurred()) return NULL;
    if (n < 0) {
        PyErr_Format(PyExc_ValueError, "step(): n (substeps) must be >= 0, got %ld", n);
        return NULL;
    }
    kernel_step(self, cmd, n, h);
    Py_RETURN_NONE;
}

/* Pickling and copy.copy / copy.deepcopy: (Kernel, (params, state), aux). */
static PyObject *Kernel_reduce(KernelObject *self, PyObject *Py_UNUSED(ignored))
{
    return Py_BuildValue("O(NN)N", (PyObject *)Py_TYPE(self), tuple_of(self->P, PARAM_SIZE),
                         tuple_of(self->s, STATE_SIZE), tuple_of(self->aux, AUX_SIZE));
}

static PyObject *Kernel_setstate(KernelObject *self, PyObject *aux)
{
    if (read_vector(aux, AUX_SIZE, "aux", self->aux) < 0) return NULL;
    Py_RETURN_NONE;
}

static PyMethodDef Kernel_methods[] = {
    {"get_state", (PyCFunction)Kernel_get_state, METH_NOARGS, "get_state() -> tuple: the 17-element state."},
    {"set_state", (PyCFunction)(void (*)(void))Kernel_set_state, METH_FASTCALL | METH_KEYWORDS,
     "set_state(state): replace the state (17 floats)."},
    {"get_aux", (PyCFunction)Kernel_get_aux, METH_NOARGS,
     "get_aux() -> tuple: specific force (3), on_ground, crashed, last touchdown speed, touchdown count."},
    {"set_aux", (PyCFunction)(void (*)(void))Kernel_set_aux, METH_FASTCALL | METH_KEYWORDS,
     "set_aux(index, value): set one auxiliary flag (to start on the ground or to clear a crash)."},
    {"set_param", (PyCFunction)(void (*)(void))Kernel_set_param, METH_FASTCALL | METH_KEYWORDS,
     "set_param(index, value): change one packed parameter (wind, rotor efficiency, ground...)."},
    {"get_params", (PyCFunction)Kernel_get_params, METH_NOARGS, "get_params() -> tuple: the parameter vector."},
    {"step", (PyCFunction)(void (*)(void))Kernel_step, METH_FASTCALL | METH_KEYWORDS,
     "step(c0, c1, c2, c3, n, h): advance n RK4 substeps of h seconds with rotor commands c0..c3 [rad/s]\n"
     "held (motor clamp and lag, lift-off check, ground contact), then the specific force into aux."},
    {"__reduce__", (PyCFunction)Kernel_reduce, METH_NOARGS, "Pickle support."},
    {"__setstate__", (PyCFunction)Kernel_setstate, METH_O, "Pickle support: restore aux."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject KernelType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "sim._kernel.Kernel",
    .tp_doc = "Kernel(params, state): compiled physics kernel, same interface and results as "
              "sim.dynamics.PyKernel.",
    .tp_basicsize = sizeof(KernelObject),
    .tp_itemsize = 0,
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_BASETYPE,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Kernel_init,
    .tp_methods = Kernel_methods,
};

/* ---------------------------------------------------------------------------------------------------------
 * Battery.step (sim/battery.py) past its argument checks, line by line.
 */

enum { B_CONFIG, B_EFFICIENCY, B_INTERNAL_RESISTANCE, B_EXTRA_RESISTANCE, B_INITIAL_DRAWN, B_CONSUMED, B_CAPACITY,
       B_CAPACITY_SCALE, B_CELLS, B_CELL_CURVE, B_AVIONICS_CURRENT, B_CURRENT, B_COUNT };
static const char *const bname_text[B_COUNT] = {
    "config", "efficiency", "internal_resistance", "_extra_resistance", "_initial_drawn_mah", "_consumed_mah",
    "capacity_mah", "_capacity_scale", "cells", "cell_curve", "avionics_current", "_current",
};
static PyObject *bname[B_COUNT];

static int battr(PyObject *obj, int which, double *out)
{
    PyObject *o = PyObject_GetAttr(obj, bname[which]);
    if (o == NULL) return -1;
    int rc = as_double(o, "battery_step", bname_text[which], out);
    Py_DECREF(o);
    return rc;
}

/* battery_step(battery, rotor_speeds, torque_coefficient, dt) -> True or None
 *
 * Battery.step(rotor_speeds, torque_coefficient, dt) on battery after its checks of dt and
 * torque_coefficient: the current and the charge drawn written as the Python writes them (abs(w) ** 3 as
 * float ** takes it, libm's pow; cell_voltage's interpolation). None, having changed nothing, when a number
 * on the way is not finite, a division would be by zero or the cell curve is not a tuple of 2 or more
 * numbers (the Python then steps and raises or carries it as it does). */
static PyObject *py_battery_step(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 4) {
        PyErr_Format(PyExc_TypeError, "battery_step() takes 4 arguments (battery, rotor_speeds, "
                     "torque_coefficient, dt), %zd given", nargs);
        return NULL;
    }
    PyObject *bat = args[0];
    double tc, dt, eff, r_int, r_extra, initial, consumed, capacity, scale, cells, avionics;
    if (as_double(args[2], "battery_step", "torque_coefficient", &tc) < 0
        || as_double(args[3], "battery_step", "dt", &dt) < 0) {
        return NULL;
    }
    PyObject *speeds = PySequence_Fast(args[1], "battery_step(): rotor_speeds must be a sequence");
    if (speeds == NULL) return NULL;
    double cube_sum = 0.0;
    int finite = 1;
    for (Py_ssize_t i = 0; i < PySequence_Fast_GET_SIZE(speeds); i++) {
        double w;
        if (as_double(PySequence_Fast_GET_ITEM(speeds, i), "battery_step", "rotor speed", &w) < 0) {
            Py_DECREF(speeds);
            return NULL;
        }
        const double cube = pow(fabs(w), 3.0);   /* abs(w) ** 3 */
        finite = finite && isfinite(cube);
        cube_sum += cube;
    }
    Py_DECREF(speeds);
    PyObject *config = PyObject_GetAttr(bat, bname[B_CONFIG]);
    if (config == NULL) return NULL;
    PyObject *curve = NULL, *result = NULL;
    if (battr(config, B_EFFICIENCY, &eff) < 0 || battr(config, B_INTERNAL_RESISTANCE, &r_int) < 0
        || battr(bat, B_EXTRA_RESISTANCE, &r_extra) < 0 || battr(bat, B_INITIAL_DRAWN, &initial) < 0
        || battr(bat, B_CONSUMED, &consumed) < 0 || battr(config, B_CAPACITY, &capacity) < 0
        || battr(bat, B_CAPACITY_SCALE, &scale) < 0 || battr(config, B_CELLS, &cells) < 0
        || battr(config, B_AVIONICS_CURRENT, &avionics) < 0
        || (curve = PyObject_GetAttr(config, bname[B_CELL_CURVE])) == NULL) {
        goto done;
    }
    const Py_ssize_t points = PyTuple_Check(curve) ? PyTuple_GET_SIZE(curve) : 0;
    if (!finite || points < 2 || eff == 0.0 || capacity * scale == 0.0) {   /* the Python's */
        result = Py_NewRef(Py_None);
        goto done;
    }
    const double power = tc * cube_sum / eff;
    const double r = r_int + r_extra;
    const double drawn = (initial + consumed) / (capacity * scale);
    double soc = 0.0 > 1.0 - drawn ? 0.0 : 1.0 - drawn;   /* max(1.0 - drawn, 0.0) */
    soc = 1.0 < soc ? 1.0 : soc;                            /* min(..., 1.0) */
    /* cell_voltage(curve, soc) */
    double clipped = 0.0 > soc ? 0.0 : soc;
    clipped = 1.0 < clipped ? 1.0 : clipped;
    const double x = clipped * (double)(points - 1);
    if (!isfinite(x)) {
        result = Py_NewRef(Py_None);
        goto done;
    }
    Py_ssize_t i = (Py_ssize_t)x;   /* int(x) of a number in [0, points - 1] */
    if (i > points - 2) i = points - 2;
    double c0, c1;
    if (as_double(PyTuple_GET_ITEM(curve, i), "battery_step", "cell_curve", &c0) < 0
        || as_double(PyTuple_GET_ITEM(curve, i + 1), "battery_step", "cell_curve", &c1) < 0) {
        goto done;
    }
    const double cell = c0 + (x - (double)i) * (c1 - c0);
    const double v_src = cells * cell - avionics * r;
    double motor;
    if (power <= 0.0 || v_src <= 0.0) {
        motor = 0.0;
    } else if (r <= 0.0) {
        motor = power / v_src;
    } else {
        const double disc = v_src * v_src - 4.0 * r * power;
        motor = disc <= 0.0 ? v_src / (2.0 * r) : (v_src - sqrt(disc)) / (2.0 * r);
    }
    const double current = motor + avionics;
    const double now = consumed + current * dt / 3.6;   /* A s -> mAh */
    if (!isfinite(current) || !isfinite(now)) {
        result = Py_NewRef(Py_None);
        goto done;
    }
    PyObject *cur = PyFloat_FromDouble(current), *con = PyFloat_FromDouble(now);
    const int rc = cur == NULL || con == NULL || PyObject_SetAttr(bat, bname[B_CURRENT], cur) < 0
                   || PyObject_SetAttr(bat, bname[B_CONSUMED], con) < 0;
    Py_XDECREF(cur);
    Py_XDECREF(con);
    if (!rc) result = Py_NewRef(Py_True);
done:
    Py_XDECREF(curve);
    Py_DECREF(config);
    return result;
}

static PyMethodDef kernel_module_methods[] = {
    {"battery_step", (PyCFunction)(void (*)(void))py_battery_step, METH_FASTCALL,
     "battery_step(battery, rotor_speeds, torque_coefficient, dt) -> True or None\n\n"
     "Battery.step in C past its argument checks (None, nothing changed: the Python steps)."},
    {NULL, NULL, 0, NULL},
};

/* ---------------------------------------------------------------------------------------------------------
 * The C API for other extensions (sim/_kernel_api.h).
 */
static void api_step(PyObject *kernel, const double *cmd, long n, double h)
{
    kernel_step((KernelObject *)kernel, cmd, n, h);
}

static const double *api_state(PyObject *kernel)
{
    return ((KernelObject *)kernel)->s;
}

static const double *api_aux(PyObject *kernel)
{
    return ((KernelObject *)kernel)->aux;
}

static SimKernelAPI kernel_api = {SIM_KERNEL_API_VERSION, &KernelType, api_step, api_state, api_aux};

/* m.name = a capsule of pointer (PyModule_Add is 3.13's). */
static int add_capsule(PyObject *m, const char *name, void *pointer, const char *capsule_name)
{
    PyObject *capsule = PyCapsule_New(pointer, capsule_name, NULL);
    if (capsule == NULL) return -1;
    int rc = PyModule_AddObjectRef(m, name, capsule);
    Py_DECREF(capsule);
    return rc;
}

static struct PyModuleDef kernel_module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "sim._kernel",
    .m_doc = "Compiled physics kernel: the RK4 substep loop of sim.dynamics in C (and Battery.step's current).",
    .m_size = -1,
    .m_methods = kernel_module_methods,
};

PyMODINIT_FUNC PyInit__kernel(void)
{
    if (PyType_Ready(&KernelType) < 0) return NULL;
    for (int i = 0; i < B_COUNT; i++) {
        if (bname[i] == NULL && (bname[i] = PyUnicode_InternFromString(bname_text[i])) == NULL) return NULL;
    }
    PyObject *m = PyModule_Create(&kernel_module);
    if (m == NULL) return NULL;
    if (PyModule_AddObjectRef(m, "Kernel", (PyObject *)&KernelType) < 0
        || PyModule_AddIntConstant(m, "STATE_SIZE", STATE_SIZE) < 0
        || PyModule_AddIntConstant(m, "PARAM_SIZE", PARAM_SIZE) < 0
        || PyModule_AddIntConstant(m, "AUX_SIZE", AUX_SIZE) < 0
        || add_capsule(m, "_C_API", &kernel_api, SIM_KERNEL_API_NAME) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
