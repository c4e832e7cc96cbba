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
 * position_update(pc, ref, pos, vel, acc, dt, integrate) is PositionController.update (vfc/control/
 * position.py: eq. (29) with eq. (27)'s drag, the tilt limit, attitude_from_acceleration's eq. (26)) in the
 * same way: the Python's operation order, libm's sin, cos, tan, asin, atan2 and sqrt (math.atan2's zero
 * conventions), math.hypot called as it is (CPython's own algorithm); it writes the controller's
 * integrators and last_accel as the Python does, and returns None, having changed nothing, when a number on
 * the way is not finite or a division would be by zero, so that the Python raises or carries it as before
 * (tests/unit/test_position_law.py: equal with ==).
 *
 * Builds against CPython 3.10-3.13 (limited to API present in all four).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

#include "_fastpath_api.h"
#include "_pymath.h"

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
    const double e_yaw = pymath_wrap_pi(target[2] - euler[2]);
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
 * PositionController.update (vfc/control/position.py) with attitude_from_acceleration, line by line.
 */

enum { P_GAINS, P_X, P_Y, P_Z, P_KP, P_KD, P_KDD, P_KI, P_I_LIMIT, P_INTEGRAL, P_DRAG, P_MASS, P_GRAVITY, P_LIMITS,
       P_MAX_TILT, P_MAX_ACCEL_Z_DOWN, P_THRUST_MIN, P_THRUST_MAX, P_POS, P_VEL, P_ACC, P_YAW, P_LAST_ACCEL,
       P_HYPOT, P_COUNT };
static const char *const pname_text[P_COUNT] = {
    "gains", "x", "y", "z", "kp", "kd", "kdd", "ki", "i_limit", "_integral", "drag", "mass", "gravity", "limits",
    "max_tilt", "max_accel_z_down", "thrust_min", "thrust_max", "pos", "vel", "acc", "yaw", "last_accel", "hypot",
};
static PyObject *pname[P_COUNT];
static PyObject *math_hypot;   /* math.hypot: CPython's own algorithm, not libm's hypot */

/* libm's sin and cos called one by one as Python's math module does (GCC would otherwise merge a sin and a
 * cos of the same angle into one sincos call, which need not round alike). */
static double (*volatile libm_sin)(double) = sin;
static double (*volatile libm_cos)(double) = cos;

static int pattr_double(PyObject *obj, int which, double *out)
{
    PyObject *o = PyObject_GetAttr(obj, pname[which]);
    if (o == NULL) return -1;
    int rc = as_double(o, pname_text[which], out);
    Py_DECREF(o);
    return rc;
}

static int pattr_vector(PyObject *obj, int which, Py_ssize_t n, double *out)
{
    PyObject *o = PyObject_GetAttr(obj, pname[which]);
    if (o == NULL) return -1;
    int rc = read_vector(o, n, pname_text[which], out);
    Py_DECREF(o);
    return rc;
}

/* position_update(pc, ref, pos, vel, acc, dt, integrate) -> (roll, pitch, thrust) or None
 *
 * PositionController.update(ref, pos, vel, acc, dt, integrate=integrate) on the PositionController pc,
 * in its operation order; it writes pc._integral's items and pc.last_accel as the Python does. None, having
 * changed nothing, when a number on the way is not finite or a division would be by zero (the Python then
 * runs the tick and raises or carries the NaN as it does). */
static PyObject *py_position_update(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 7) {
        PyErr_Format(PyExc_TypeError, "position_update() takes 7 arguments (pc, ref, pos, vel, acc, dt, "
                     "integrate), %zd given", nargs);
        return NULL;
    }
    PyObject *pc = args[0], *ref = args[1];
    double pos[3], vel[3], acc[3], dt, rp[3], rv[3], ra[3], yaw, integral[3], drag[3], mass, gravity;
    double kp[3], kd[3], kdd[3], ki[3], ilim[3], max_tilt, max_down, t_min, t_max;
    const int integrate = PyObject_IsTrue(args[6]);
    if (integrate < 0) return NULL;
    if (read_vector(args[2], 3, "pos", pos) < 0 || read_vector(args[3], 3, "vel", vel) < 0
        || read_vector(args[4], 3, "acc", acc) < 0 || as_double(args[5], "dt", &dt) < 0
        || pattr_vector(ref, P_POS, 3, rp) < 0 || pattr_vector(ref, P_VEL, 3, rv) < 0
        || pattr_vector(ref, P_ACC, 3, ra) < 0 || pattr_double(ref, P_YAW, &yaw) < 0
        || pattr_vector(pc, P_DRAG, 3, drag) < 0 || pattr_double(pc, P_MASS, &mass) < 0
        || pattr_double(pc, P_GRAVITY, &gravity) < 0) {
        return NULL;
    }
    PyObject *list = PyObject_GetAttr(pc, pname[P_INTEGRAL]);
    if (list == NULL) return NULL;
    PyObject *gains = NULL, *limits = NULL, *result = NULL;
    if (!PyList_CheckExact(list) || PyList_GET_SIZE(list) != 3) {   /* not the Python's list: the Python */
        result = Py_NewRef(Py_None);
        goto done;
    }
    if (read_vector(list, 3, "_integral", integral) < 0 || (gains = PyObject_GetAttr(pc, pname[P_GAINS])) == NULL
        || (limits = PyObject_GetAttr(pc, pname[P_LIMITS])) == NULL
        || pattr_double(limits, P_MAX_TILT, &max_tilt) < 0 || pattr_double(limits, P_MAX_ACCEL_Z_DOWN, &max_down) < 0
        || pattr_double(limits, P_THRUST_MIN, &t_min) < 0 || pattr_double(limits, P_THRUST_MAX, &t_max) < 0) {
        goto done;
    }
    for (int i = 0; i < 3; i++) {
        PyObject *ax = PyObject_GetAttr(gains, pname[P_X + i]);
        if (ax == NULL) goto done;
        const int rc = pattr_double(ax, P_KP, &kp[i]) < 0 || pattr_double(ax, P_KD, &kd[i]) < 0
                       || pattr_double(ax, P_KDD, &kdd[i]) < 0 || pattr_double(ax, P_KI, &ki[i]) < 0
                       || pattr_double(ax, P_I_LIMIT, &ilim[i]) < 0;
        Py_DECREF(ax);
        if (rc) goto done;
    }
    if (mass == 0.0) {   /* drag / mass: ZeroDivisionError in the Python */
        result = Py_NewRef(Py_None);
        goto done;
    }
    /* eq. (29) with eq. (27)'s drag, per axis */
    double d[3], integ[3];
    int written[3] = {0, 0, 0};
    for (int i = 0; i < 3; i++) {
        const double e_p = rp[i] - pos[i];
        integ[i] = integral[i];
        if (integrate && ki[i] > 0.0) {
            const double v = integral[i] + ki[i] * e_p * dt;
            const double lo = -ilim[i];
            const double m = v < ilim[i] ? v : ilim[i];   /* min(i_limit, v) */
            integ[i] = m > lo ? m : lo;                    /* max(-i_limit, ...) */
            written[i] = 1;
        }
        d[i] = ra[i] + kp[i] * e_p + kd[i] * (rv[i] - vel[i]) + kdd[i] * (ra[i] - acc[i]) + integ[i]
               + drag[i] * vel[i] / mass;
    }
    const double down = -max_down;
    d[2] = down > d[2] ? down : d[2];   /* max(d[2], -max_accel_z_down) */
    int finite = isfinite(d[0]) && isfinite(d[1]) && isfinite(d[2]) && isfinite(max_tilt) && isfinite(yaw)
                 && isfinite(gravity);
    if (!finite) {
        result = Py_NewRef(Py_None);
        goto done;
    }
    PyObject *hx = PyFloat_FromDouble(d[0]), *hy = PyFloat_FromDouble(d[1]);
    PyObject *hargs[2] = {hx, hy};
    PyObject *hobj = hx != NULL && hy != NULL ? PyObject_Vectorcall(math_hypot, hargs, 2, NULL) : NULL;
    Py_XDECREF(hx);
    Py_XDECREF(hy);
    if (hobj == NULL) goto done;
    const double h = PyFloat_AsDouble(hobj);
    Py_DECREF(hobj);
    const double h_max = (d[2] + gravity) * tan(max_tilt);
    if (!isfinite(h_max)) {
        result = Py_NewRef(Py_None);
        goto done;
    }
    if (h > h_max && h_max > 0.0) {
        d[0] *= h_max / h;
        d[1] *= h_max / h;
    }
    /* attitude_from_acceleration(d, ref.yaw, mass, gravity), eq. (26) */
    const double sy = libm_sin(yaw), cy = libm_cos(yaw);
    const double dzg = d[2] + gravity;
    const double norm = sqrt(d[0] * d[0] + d[1] * d[1] + dzg * dzg);
    if (!(norm != 0.0) || !isfinite(norm)) {
        result = Py_NewRef(Py_None);
        goto done;
    }
    double arg = (d[0] * sy - d[1] * cy) / norm;
    arg = arg < 1.0 ? arg : 1.0;     /* min(1.0, ...) */
    arg = arg > -1.0 ? arg : -1.0;   /* max(-1.0, ...) */
    const double roll = asin(arg);
    const double pitch = pymath_atan2(d[0] * cy + d[1] * sy, dzg);
    const double sf = libm_sin(roll), cf = libm_cos(roll);
    const double st = libm_sin(pitch), ct = libm_cos(pitch);
    double thrust = mass * (d[0] * (st * cy * cf + sy * sf) + d[1] * (st * sy * cf - cy * sf) + dzg * ct * cf);
    if (!isfinite(roll) || !isfinite(pitch) || !isfinite(thrust)) {
        result = Py_NewRef(Py_None);
        goto done;
    }
    const double m = thrust < t_max ? thrust : t_max;   /* min(thrust_max, thrust) */
    thrust = m > t_min ? m : t_min;                      /* max(thrust_min, ...) */
    /* commit: the integrators written, last_accel, the targets */
    for (int i = 0; i < 3; i++) {
        if (!written[i]) continue;
        PyObject *f = PyFloat_FromDouble(integ[i]);
        if (f == NULL || PyList_SetItem(list, i, f) < 0) goto done;   /* steals f */
    }
    PyObject *last = Py_BuildValue("(ddd)", d[0], d[1], d[2]);
    if (last == NULL) goto done;
    const int rc = PyObject_SetAttr(pc, pname[P_LAST_ACCEL], last);
    Py_DECREF(last);
    if (rc < 0) goto done;
    result = Py_BuildValue("(ddd)", roll, pitch, thrust);
done:
    Py_DECREF(list);
    Py_XDECREF(gains);
    Py_XDECREF(limits);
    return result;
}

/* ---------------------------------------------------------------------------------------------------------
 * StraightLeg.advance (vfc/control/trajectory.py) with _const_jerk, _brake_plan, _follow, _stop_distance,
 * _speed_jerk and _fits, line by line.
 */

#define MAX_PHASES 64   /* _brake_plan's phases; a plan longer than this is the Python's */

/* _const_jerk(s, v, a, jerk, t) into out. */
static void const_jerk(double s, double v, double a, double jerk, double t, double *out)
{
    out[0] = s + t * (v + t * (0.5 * a + t * jerk / 6.0));
    out[1] = v + t * (a + 0.5 * jerk * t);
    out[2] = a + jerk * t;
}

/* _brake_plan(v, a, accel, jerk) as (jerk, duration) pairs into phases; their count, or -1 when more than
 * MAX_PHASES (the recursion of its first branch, unrolled). */
static int brake_plan(double v, double a, double accel, double jerk, double (*phases)[2])
{
    int n = 0;
    for (;;) {
        v = 0.0 > v ? 0.0 : v;   /* max(v, 0.0) */
        if (v <= 0.0 && a <= 0.0) return n;
        if (n + 3 > MAX_PHASES) return -1;
        if (a < -accel) {
            const double t = (-accel - a) / jerk;
            double out[3];
            const_jerk(0.0, v, a, jerk, t, out);
            phases[n][0] = jerk;
            phases[n][1] = t;
            n++;
            if (!(out[1] > 0.0)) return n;
            v = out[1];
            a = out[2];
            continue;
        }
        if (a < 0.0 && v < a * a / (2.0 * jerk)) {
            const double x = a * a - 2.0 * jerk * v;
            phases[n][0] = jerk;
            phases[n][1] = (-a - sqrt(x > 0.0 ? x : 0.0)) / jerk;   /* max(0.0, x) */
            return n + 1;
        }
        double peak = sqrt(0.5 * a * a + jerk * v);
        double hold = 0.0;
        if (peak > accel) {
            peak = accel;
            hold = (v + 0.5 * a * a / jerk - accel * accel / jerk) / accel;
        }
        phases[n][0] = -jerk;
        phases[n][1] = (a + peak) / jerk;
        phases[n + 1][0] = 0.0;
        phases[n + 1][1] = hold;
        phases[n + 2][0] = jerk;
        phases[n + 2][1] = peak / jerk;
        return n + 3;
    }
}

/* _follow(s, v, a, phases, t) into out (s, v, a); returns whether the phases are over. */
static int follow(double s, double v, double a, double (*phases)[2], int n, double t, double *out)
{
    for (int i = 0; i < n; i++) {
        const double duration = phases[i][1];
        const double step = t < duration ? t : duration;   /* min(duration, t) */
        double next[3];
        const_jerk(s, v, a, phases[i][0], step, next);
        s = next[0];
        v = next[1];
        a = next[2];
        t -= step;
        if (t <= 0.0 && step < duration) {
            out[0] = s;
            out[1] = v;
            out[2] = a;
            return 0;
        }
    }
    out[0] = s;
    out[1] = 0.0;
    out[2] = 0.0;
    return 1;
}

/* _stop_distance(v, a, accel, jerk) into *out; -1 for a plan longer than MAX_PHASES. */
static int stop_distance(double v, double a, double accel, double jerk, double *out)
{
    double phases[MAX_PHASES][2], end[3];
    const int n = brake_plan(v, a, accel, jerk, phases);
    if (n < 0) return -1;
    follow(0.0, v, a, phases, n, Py_HUGE_VAL, end);
    *out = end[0];
    return 0;
}

typedef struct {
    double s, length, v_max, accel, jerk;
} Leg;

/* StraightLeg._fits(v, a, jerk, dt) into *fits; -1 for a plan longer than MAX_PHASES. */
static int leg_fits(const Leg *L, double v, double a, double jerk, double dt, int *fits)
{
    double next[3], stop;
    const_jerk(L->s, v, a, jerk, dt, next);
    if (stop_distance(next[1], next[2], L->accel, L->jerk, &stop) < 0) return -1;
    *fits = next[0] + stop <= L->length;
    return 0;
}

/* leg_advance(s, v, a, length, v_max, accel, jerk, dt) -> (s, v, a) or None
 *
 * StraightLeg.advance(dt) for a leg at (s, v, a) of that length, speed limit and acceleration and jerk
 * limits, past its checks (dt > 0, not done): the new (s, v, a). None for a number that is not finite or a
 * stop plan longer than MAX_PHASES phases (the Python then advances). */
static PyObject *py_leg_advance(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    static const char *const names[8] = {"s", "v", "a", "length", "v_max", "accel", "jerk", "dt"};
    double x[8];
    if (nargs != 8) {
        PyErr_Format(PyExc_TypeError, "leg_advance() takes 8 arguments (s, v, a, length, v_max, accel, jerk, "
                     "dt), %zd given", nargs);
        return NULL;
    }
    for (int i = 0; i < 8; i++) {
        if (as_double(args[i], names[i], &x[i]) < 0) return NULL;
        if (!isfinite(x[i])) Py_RETURN_NONE;
    }
    double s = x[0], v = x[1], a = x[2];
    const double dt = x[7], am = x[5], jm = x[6];
    const Leg L = {x[0], x[3], x[4], am, jm};
    if (!(dt > 0.0 && am > 0.0 && jm > 0.0)) Py_RETURN_NONE;   /* the Python raises or divides by zero */
    /* j_lo, j_hi = max(-jm, (-am - a) / dt), min(jm, (am - a) / dt) */
    const double lo0 = (-am - a) / dt, hi0 = (am - a) / dt;
    double j_lo = lo0 > -jm ? lo0 : -jm;
    double j_hi = hi0 < jm ? hi0 : jm;
    if (j_hi < j_lo) j_lo = j_hi = a > 0.0 ? -jm : jm;
    /* _speed_jerk(v, a, dt) */
    const double h = 0.5 * dt;
    const double c = v + a * h - L.v_max;
    const double root = sqrt(4.0 * h * h + 2.0 * fabs(c) / jm);
    const double a_next = c <= 0.0 ? jm * (root - 2.0 * h) : jm * (2.0 * h - root);
    const double speed_jerk = (a_next - a) / dt;
    const double m = speed_jerk < j_hi ? speed_jerk : j_hi;   /* min(j_hi, ...) */
    const double j_top = m > j_lo ? m : j_lo;                   /* max(j_lo, ...) */
    int arrived = 0, fits;
    double out[3];
    if (leg_fits(&L, v, a, j_top, dt, &fits) < 0) Py_RETURN_NONE;
    if (fits) {
        const_jerk(s, v, a, j_top, dt, out);
    } else {
        int fits_lo = 0, beyond = 0;
        double stop = 0.0;
        if (leg_fits(&L, v, a, j_lo, dt, &fits_lo) < 0) Py_RETURN_NONE;
        if (fits_lo) {
            if (stop_distance(v, a, am, jm, &stop) < 0) Py_RETURN_NONE;
            beyond = L.length - s - stop > 1e-9;
        }
        if (fits_lo && beyond) {   /* the step that starts braking: land on the boundary */
            double lo = j_lo, hi = j_top;
            while (hi - lo > 1e-9 * jm) {
                const double mid = 0.5 * (lo + hi);
                if (leg_fits(&L, v, a, mid, dt, &fits) < 0) Py_RETURN_NONE;
                if (fits) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            const_jerk(s, v, a, lo, dt, out);
        } else {                   /* on the boundary (or past it): brake by the plan */
            double phases[MAX_PHASES][2];
            const int n = brake_plan(v, a, am, jm, phases);
            if (n < 0) Py_RETURN_NONE;
            arrived = follow(s, v, a, phases, n, dt, out);
        }
    }
    s = out[0];
    v = out[1];
    a = out[2];
    if (arrived || s >= L.length || v <= 0.0) {
        s = L.length;
        v = 0.0;
        a = 0.0;
    }
    return Py_BuildValue("(ddd)", s, v, a);
}

static PyMethodDef module_methods[] = {
    {"leg_advance", (PyCFunction)(void (*)(void))py_leg_advance, METH_FASTCALL,
     "leg_advance(s, v, a, length, v_max, accel, jerk, dt) -> (s, v, a) or None\n\n"
     "StraightLeg.advance(dt) in C for a leg at (s, v, a) (None: the Python advances; see the source)."},
    {"position_update", (PyCFunction)(void (*)(void))py_position_update, METH_FASTCALL,
     "position_update(pc, ref, pos, vel, acc, dt, integrate) -> (roll, pitch, thrust) or None\n\n"
     "PositionController.update(ref, pos, vel, acc, dt, integrate=integrate) on pc, in C (None, nothing\n"
     "changed, when a number on the way is not finite: the Python then runs)."},
    {NULL, NULL, 0, NULL},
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
    .m_doc = "Compiled fast path of the 400 Hz attitude loop and the position controller (see vfc.control.fastpath).",
    .m_size = -1,
    .m_methods = module_methods,
};

PyMODINIT_FUNC PyInit__fastpath(void)
{
    if (PyType_Ready(&LawType) < 0) return NULL;
    for (int i = 0; i < P_COUNT; i++) {
        if (pname[i] == NULL && (pname[i] = PyUnicode_InternFromString(pname_text[i])) == NULL) return NULL;
    }
    if (math_hypot == NULL) {
        PyObject *math = PyImport_ImportModule("math");
        if (math == NULL) return NULL;
        math_hypot = PyObject_GetAttr(math, pname[P_HYPOT]);
        Py_DECREF(math);
        if (math_hypot == NULL) return NULL;
    }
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
