/* vfc._estimator: the estimator's per-IMU-sample work in C, the same arithmetic as the Python reference.
 *
 *   mahony_update(att, gyro, accel, dt)    = AttitudeFilter.update       (vfc/estimator/attitude.py)
 *   imu_step(att, gyro, accel, dt, gravity, up, east, north)
 *                                          = AttitudeFilter.update, then AxisKalman.predict of the up axis
 *                                            and (east, north not None) of the horizontal axes with the
 *                                            world-frame kinematic acceleration (fwx, fwy, fwz - gravity),
 *                                            which it returns                (vfc/estimator/estimator.py)
 *   euler_from_quat(w, x, y, z)            = sim.rotation.euler_from_quat
 *   fuse(axis, now, z_pos, var_pos, z_vel, var_vel)
 *                                          = AxisKalman.propagate(now), .update(POSITION, z_pos, var_pos),
 *                                            then (z_vel not None) .update(VELOCITY, z_vel, var_vel)
 *                                                                            (vfc/estimator/kalman.py)
 *   estimate_vectors(east, north, up, att, acc)
 *                                          = the vectors of Estimator._publish: ((p_e, p_n, p_u),
 *                                            (v_e, v_n, v_u), acc - (b_e, b_n, b_u), euler of att's
 *                                            quaternion, err_x^2 + err_y^2 of att)
 *   update(est, readings, dt, estimate_class)
 *                                          = Estimator.update(readings, dt), the whole tick, for the ticks
 *                                            it can take (the conditions at py_update); None, and nothing
 *                                            changed, for the others
 *   constants(gps_height_tau, wgs84_a, wgs84_e2, fix_3d)
 *                                          = the Python constants update's GPS tick uses
 *                                                                            (vfc/estimator/estimator.py)
 *
 * The state stays in the Python objects: these functions read it and write it back, so the Python classes
 * remain the one definition of the filters and the reference the tests compare against
 * (tests/unit/test_estimator_fastpath.py: equal with ==). AttitudeFilter's and AxisKalman's numbers live in
 * their C bases AttitudeState and AxisState (defined here, T_DOUBLE members: the Python code reads and
 * writes them as floats, these functions as doubles, no float object made per value); the Estimator's,
 * SensorWatch's and the samples' are Python slots.
 *
 * Every expression is written in the order Python evaluates it (a * b * c is (a * b) * c, a + b + c is
 * (a + b) + c), and setup.py builds with -std=c99, under which GCC does not contract a * b + c into a fused
 * multiply-add; sqrt, atan2 and asin are the libm functions Python's math module calls. A division by zero
 * that would raise ZeroDivisionError in Python raises it here too (before any state is written).
 *
 * Slots and T_DOUBLE members are read and written directly at their offsets in the object (what CPython's
 * member descriptors do), found once per class from its member descriptors and found again when the class
 * changes (its version tag); an attribute that is neither, in the object's class, goes through getattr and
 * setattr instead.
 *
 * Builds against CPython 3.10-3.13.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <structmember.h>
#include <math.h>

#include "_estimator_api.h"
#include "_pymath.h"

/* Attribute names, interned once at import. */
enum {
    A_QW, A_QX, A_QY, A_QZ, A_BX, A_BY, A_BZ, A_COMP_X, A_COMP_Y, A_ERR_X, A_ERR_Y, A_YAW_ERR, A_GRAVITY,
    A_GATE_SCALE, A_KI, A_KP, A_RATES, A_P, A_V, A_B, A_P00, A_P01, A_P02, A_P11, A_P12, A_P22, A_T_COV,
    A_ACCEL_PSD, A_BIAS_PSD, A_MAG_ANGLE, A_MAG_WEIGHT,
    /* Estimator */
    A_INITIALISED, A_TIME, A_CONFIG, A_ATTITUDE, A_EAST, A_NORTH, A_UP, A_WATCH, A_LIVE, A_ACC_IN,
    A_GAIN_SWITCH, A_COMP_UNTIL, A_GPS_VEL, A_HEADING_SET, A_ERR_LIMIT2, A_BARO_REF, A_ESTIMATE,
    /* SensorReadings and SensorWatch (the same names), the samples */
    A_IMU, A_BARO, A_GPS, A_MAG, A_FIX, A_GYRO, A_ACCEL, A_ALTITUDE, A_FIELD_GAUSS,
    /* EstimatorConfig */
    A_IMU_TIMEOUT, A_BARO_TIMEOUT, A_GPS_TIMEOUT, A_MAG_TIMEOUT, A_COAST_TIME, A_ATT_OK_TIME, A_BARO_STD,
    /* NavEstimate, in its field order (A_RATES above is its fifth) */
    A_POS, A_VEL, A_ACC, A_EULER, A_ATTITUDE_OK, A_ALTITUDE_OK, A_POSITION_OK,
    /* the GPS tick: Estimator, LocalTangentPlane, GpsSample, EstimatorConfig */
    A_LTP, A_GPS_HEIGHT_REF, A_LTP_C, A_LTP_O, A_LAT_DEG, A_LON_DEG, A_ALT_M, A_VELOCITY, A_EPH, A_EPV,
    A_FIX_TYPE, A_GPS_VEL_STD, A_ACCEL_COMP,
    A_COUNT
};
static const char *const attr_text[A_COUNT] = {
    "qw", "qx", "qy", "qz", "bx", "by", "bz", "comp_x", "comp_y", "err_x", "err_y", "yaw_err", "gravity",
    "gate_scale", "ki", "kp", "rates", "p", "v", "b", "P00", "P01", "P02", "P11", "P12", "P22", "t_cov",
    "accel_psd", "bias_psd", "mag_angle", "mag_weight",
    "initialised", "time", "config", "attitude", "east", "north", "up", "watch", "_horizontal_live", "_acc_in",
    "_gain_switch", "_comp_until", "_gps_vel", "_heading_set", "_err_limit2", "_baro_ref", "estimate",
    "imu", "baro", "gps", "mag", "fix", "gyro", "accel", "altitude", "field_gauss",
    "imu_timeout", "baro_timeout", "gps_timeout", "mag_timeout", "coast_time", "att_ok_time", "baro_std",
    "pos", "vel", "acc", "euler", "attitude_ok", "altitude_ok", "position_ok",
    "_ltp", "_gps_height_ref", "_c", "_o", "lat_deg", "lon_deg", "alt_m", "velocity", "eph", "epv",
    "fix_type", "gps_vel_std", "accel_comp",
};
static PyObject *attr[A_COUNT];

static const double TILT_TAU = 1.0;   /* s, attitude.py's _TILT_TAU */

/* ---------------------------------------------------------------------------------------------------------
 * Argument and attribute handling.
 */

/* Where each attribute lives in instances of one class: the slot's offset, or -1 (use getattr/setattr). */
typedef struct {
    PyTypeObject *type;       /* a strong reference while cached */
    unsigned int version;     /* the class's tp_version_tag when the offsets were found */
    Py_ssize_t offset[A_COUNT];
    char is_double[A_COUNT];  /* 1: a T_DOUBLE member (a C double in the object), 0: an object slot */
    int fill;                 /* a NavEstimate-like class make_estimate may fill slot by slot (see there) */
} Layout;

#define MAX_LAYOUTS 16
static Layout layouts[MAX_LAYOUTS];

static void find_offsets(Layout *L, PyTypeObject *tp)
{
    for (int i = 0; i < A_COUNT; i++) {
        L->offset[i] = -1;
        PyObject *d = PyObject_GetAttr((PyObject *)tp, attr[i]);   /* a member descriptor returns itself */
        if (d == NULL) {
            PyErr_Clear();
            continue;
        }
        L->is_double[i] = 0;
        if (Py_IS_TYPE(d, &PyMemberDescr_Type)) {
            PyMemberDef *m = ((PyMemberDescrObject *)d)->d_member;
            if (((PyMemberDescrObject *)d)->d_common.d_type == tp
                || PyType_IsSubtype(tp, ((PyMemberDescrObject *)d)->d_common.d_type)) {
                if ((m->type == T_OBJECT_EX || m->type == T_DOUBLE) && !(m->flags & READONLY)) {
                    L->offset[i] = m->offset;
                    L->is_double[i] = m->type == T_DOUBLE;
                }
            }
        }
        Py_DECREF(d);
    }
    /* A dataclass whose generated __init__ only assigns its fields: no __post_init__, object's __new__. */
    L->fill = tp->tp_new == PyBaseObject_Type.tp_new && tp->tp_alloc != NULL;
    for (int i = A_POS; i <= A_POSITION_OK && L->fill; i++) L->fill = L->offset[i] >= 0 && !L->is_double[i];
    L->fill = L->fill && L->offset[A_RATES] >= 0 && !L->is_double[A_RATES];
    static const char *const need[2] = {"__dataclass_fields__", "__post_init__"};
    for (int i = 0; i < 2 && L->fill; i++) {
        PyObject *o = PyObject_GetAttrString((PyObject *)tp, need[i]);
        if (o == NULL) PyErr_Clear();
        L->fill = (o != NULL) == (i == 0);
        Py_XDECREF(o);
    }
}

/* The layout of instances of tp, or NULL (then every attribute goes through getattr/setattr). */
static const Layout *layout_of_type(PyTypeObject *tp)
{
    Layout *free_slot = NULL;
    for (int i = 0; i < MAX_LAYOUTS; i++) {
        Layout *L = &layouts[i];
        if (L->type == tp) {
            if ((tp->tp_flags & Py_TPFLAGS_VALID_VERSION_TAG) && tp->tp_version_tag == L->version) return L;
            find_offsets(L, tp);   /* the class changed since */
            L->version = (tp->tp_flags & Py_TPFLAGS_VALID_VERSION_TAG) ? tp->tp_version_tag : 0;
            return L;
        }
        if (L->type == NULL && free_slot == NULL) free_slot = L;
    }
    if (free_slot == NULL) return NULL;
    find_offsets(free_slot, tp);
    free_slot->version = (tp->tp_flags & Py_TPFLAGS_VALID_VERSION_TAG) ? tp->tp_version_tag : 0;
    Py_INCREF(tp);
    free_slot->type = tp;
    return free_slot;
}

/* The layout of obj's class, or NULL. */
static const Layout *layout_of(PyObject *obj)
{
    return layout_of_type(Py_TYPE(obj));
}

/* The attribute's value (a new reference), or NULL with the exception getattr raises. */
static PyObject *get_o(PyObject *obj, const Layout *L, int which)
{
    if (L != NULL && L->offset[which] >= 0) {
        if (L->is_double[which]) return PyFloat_FromDouble(*(double *)((char *)obj + L->offset[which]));
        PyObject *o = *(PyObject **)((char *)obj + L->offset[which]);
        if (o != NULL) {
            Py_INCREF(o);
            return o;
        }
    }
    return PyObject_GetAttr(obj, attr[which]);
}

/* The attribute's truth value (0 or 1), or -1 with an exception. */
static int get_truth(PyObject *obj, const Layout *L, int which)
{
    PyObject *o = get_o(obj, L, which);
    if (o == NULL) return -1;
    int rc = PyObject_IsTrue(o);
    Py_DECREF(o);
    return rc;
}

static int get_d(PyObject *obj, const Layout *L, int which, double *out)
{
    if (L != NULL && L->offset[which] >= 0) {
        if (L->is_double[which]) {
            *out = *(double *)((char *)obj + L->offset[which]);
            return 0;
        }
        PyObject *o = *(PyObject **)((char *)obj + L->offset[which]);
        if (o != NULL) return to_double(o, attr_text[which], out);
    }
    PyObject *o = PyObject_GetAttr(obj, attr[which]);   /* not a slot, or unset: getattr raises as Python */
    if (o == NULL) return -1;
    int rc = to_double(o, attr_text[which], out);
    Py_DECREF(o);
    return rc;
}

static int set_o(PyObject *obj, const Layout *L, int which, PyObject *value)
{
    if (L != NULL && L->offset[which] >= 0 && L->is_double[which]) {
        return PyObject_SetAttr(obj, attr[which], value);   /* the member's own conversion and errors */
    }
    if (L != NULL && L->offset[which] >= 0) {
        PyObject **slot = (PyObject **)((char *)obj + L->offset[which]);
        PyObject *old = *slot;
        Py_INCREF(value);
        *slot = value;
        Py_XDECREF(old);
        return 0;
    }
    return PyObject_SetAttr(obj, attr[which], value);
}

static int set_d(PyObject *obj, const Layout *L, int which, double value)
{
    if (L != NULL && L->offset[which] >= 0 && L->is_double[which]) {
        *(double *)((char *)obj + L->offset[which]) = value;
        return 0;
    }
    PyObject *f = PyFloat_FromDouble(value);
    if (f == NULL) return -1;
    int rc = set_o(obj, L, which, f);
    Py_DECREF(f);
    return rc;
}

/* Exactly three real numbers from a sequence (a tuple takes the fast path); errors name the argument. */
static int read3(PyObject *seq, const char *name, double *out)
{
    PyObject *fast = PyTuple_CheckExact(seq) ? (Py_INCREF(seq), seq) : PySequence_Fast(seq, "");
    if (fast == NULL) {
        PyErr_Format(PyExc_TypeError, "%s must be a sequence of 3 numbers, not %.100s", name,
                     Py_TYPE(seq)->tp_name);
        return -1;
    }
    if (PySequence_Fast_GET_SIZE(fast) != 3) {
        PyErr_Format(PyExc_ValueError, "%s must have 3 values, got %zd", name, PySequence_Fast_GET_SIZE(fast));
        Py_DECREF(fast);
        return -1;
    }
    PyObject **items = PySequence_Fast_ITEMS(fast);
    for (int i = 0; i < 3; i++) {
        if (to_double(items[i], name, &out[i]) < 0) {
            Py_DECREF(fast);
            return -1;
        }
    }
    Py_DECREF(fast);
    return 0;
}

static PyObject *tuple3(double a, double b, double c)
{
    const double v[3] = {a, b, c};
    return float_tuple(v, 3);
}

/* ---------------------------------------------------------------------------------------------------------
 * AttitudeFilter.update, line by line. Writes the specific force in the world frame to fw.
 */
static int mahony(PyObject *att, PyObject *gyro_seq, PyObject *accel_seq, double dt, double *fw)
{
    double w, x, y, z, bx0, by0, bz0, comp_x, comp_y, err_x, err_y, yaw_err, gravity, gate_scale, ki0, kp;
    double gyro[3], accel[3];
    const Layout *L = layout_of(att);
    if (get_d(att, L, A_QW, &w) < 0 || get_d(att, L, A_QX, &x) < 0 || get_d(att, L, A_QY, &y) < 0
        || get_d(att, L, A_QZ, &z) < 0 || get_d(att, L, A_COMP_X, &comp_x) < 0 || get_d(att, L, A_COMP_Y, &comp_y) < 0
        || get_d(att, L, A_GRAVITY, &gravity) < 0 || get_d(att, L, A_GATE_SCALE, &gate_scale) < 0
        || get_d(att, L, A_ERR_X, &err_x) < 0 || get_d(att, L, A_ERR_Y, &err_y) < 0
        || get_d(att, L, A_YAW_ERR, &yaw_err) < 0 || get_d(att, L, A_KI, &ki0) < 0 || get_d(att, L, A_BX, &bx0) < 0
        || get_d(att, L, A_BY, &by0) < 0 || get_d(att, L, A_BZ, &bz0) < 0 || get_d(att, L, A_KP, &kp) < 0) {
        return -1;
    }
    if (read3(accel_seq, "accel", accel) < 0 || read3(gyro_seq, "gyro", gyro) < 0) return -1;

    const double xx = x * x, yy = y * y, zz = z * z;
    const double xy = x * y, xz = x * z, yz = y * z;
    const double wx = w * x, wy = w * y, wz = w * z;
    const double r00 = 1.0 - 2.0 * (yy + zz);
    const double r01 = 2.0 * (xy - wz);
    const double r02 = 2.0 * (xz + wy);
    const double r10 = 2.0 * (xy + wz);
    const double r11 = 1.0 - 2.0 * (xx + zz);
    const double r12 = 2.0 * (yz - wx);
    const double r20 = 2.0 * (xz - wy);
    const double r21 = 2.0 * (yz + wx);
    const double r22 = 1.0 - 2.0 * (xx + yy);
    const double fx = accel[0], fy = accel[1], fz = accel[2];
    const double fwx = r00 * fx + r01 * fy + r02 * fz;
    const double fwy = r10 * fx + r11 * fy + r12 * fz;
    const double fwz = r20 * fx + r21 * fy + r22 * fz;
    const double ux = fwx - comp_x;
    const double uy = fwy - comp_y;
    const double n = sqrt(ux * ux + uy * uy + fwz * fwz);
    const double weight = 1.0 - fabs(n - gravity) * gate_scale;
    double ex, ey;
    int tilt = weight > 0.0;
    if (tilt) {
        if (n == 0.0) {
            PyErr_SetString(PyExc_ZeroDivisionError, "float division by zero");
            return -1;
        }
        const double k = weight / n;
        ex = uy * k;
        ey = -ux * k;
        const double c = dt / TILT_TAU;
        err_x += (ex - err_x) * c;
        err_y += (ey - err_y) * c;
    } else {
        ex = ey = 0.0;
    }
    const double ez = yaw_err;
    const double ebx = r00 * ex + r10 * ey + r20 * ez;
    const double eby = r01 * ex + r11 * ey + r21 * ez;
    const double ebz = r02 * ex + r12 * ey + r22 * ez;
    const double ki = ki0 * dt;
    const double bx = bx0 - ki * ebx;
    const double by = by0 - ki * eby;
    const double bz = bz0 - ki * ebz;
    double p = gyro[0] - bx, q = gyro[1] - by, r = gyro[2] - bz;
    PyObject *rates = tuple3(p, q, r);
    if (rates == NULL) return -1;
    p += kp * ebx;
    q += kp * eby;
    r += kp * ebz;
    const double h = 0.5 * dt;
    const double nw = w - h * (x * p + y * q + z * r);
    const double nx = x + h * (w * p + y * r - z * q);
    const double ny = y + h * (w * q + z * p - x * r);
    const double nz = z + h * (w * r + x * q - y * p);
    const double norm = sqrt(nw * nw + nx * nx + ny * ny + nz * nz);
    if (norm == 0.0) {
        Py_DECREF(rates);
        PyErr_SetString(PyExc_ZeroDivisionError, "float division by zero");
        return -1;
    }
    const double s = 1.0 / norm;
    int rc = set_o(att, L, A_RATES, rates);
    Py_DECREF(rates);
    if (rc < 0 || (tilt && (set_d(att, L, A_ERR_X, err_x) < 0 || set_d(att, L, A_ERR_Y, err_y) < 0))
        || set_d(att, L, A_BX, bx) < 0 || set_d(att, L, A_BY, by) < 0 || set_d(att, L, A_BZ, bz) < 0
        || set_d(att, L, A_QW, nw * s) < 0 || set_d(att, L, A_QX, nx * s) < 0 || set_d(att, L, A_QY, ny * s) < 0
        || set_d(att, L, A_QZ, nz * s) < 0) {
        return -1;
    }
    fw[0] = fwx;
    fw[1] = fwy;
    fw[2] = fwz;
    return 0;
}

/* AxisKalman.predict: the state over dt with the acceleration a held constant. */
static int axis_predict(PyObject *axis, double a, double dt)
{
    double p, v, b;
    const Layout *L = layout_of(axis);
    if (get_d(axis, L, A_P, &p) < 0 || get_d(axis, L, A_V, &v) < 0 || get_d(axis, L, A_B, &b) < 0) return -1;
    const double u = a - b;
    p += (v + 0.5 * u * dt) * dt;
    if (set_d(axis, L, A_P, p) < 0 || set_d(axis, L, A_V, v + u * dt) < 0) return -1;
    return 0;
}

/* The Kalman filter of one axis, as AxisKalman's slots. */
typedef struct {
    double p, v, b, P00, P01, P02, P11, P12, P22, t_cov;
} Axis;

/* AxisKalman.propagate, line by line. */
static void axis_propagate(Axis *A, double qa, double qb, double now)
{
    const double T = now - A->t_cov;
    if (T <= 0.0) return;
    A->t_cov = now;
    const double c = -0.5 * T * T;
    const double P00 = A->P00, P01 = A->P01, P02 = A->P02, P11 = A->P11, P12 = A->P12, P22 = A->P22;
    const double a00 = P00 + T * P01 + c * P02;
    const double a01 = P01 + T * P11 + c * P12;
    const double a02 = P02 + T * P12 + c * P22;
    const double a11 = P11 - T * P12;
    const double a12 = P12 - T * P22;
    const double T2 = T * T;
    const double T3 = T2 * T;
    A->P00 = a00 + T * a01 + c * a02 + qa * T3 / 3.0 + qb * T2 * T3 / 20.0;
    A->P01 = a01 - T * a02 + qa * T2 / 2.0 + qb * T2 * T2 / 8.0;
    A->P02 = a02 - qb * T3 / 6.0;
    A->P11 = a11 - T * a12 + qa * T + qb * T3 / 3.0;
    A->P12 = a12 - qb * T2 / 2.0;
    A->P22 = P22 + qb * T;
}

/* AxisKalman.update, line by line; velocity: 0 for POSITION, 1 for VELOCITY. -1 on a zero S (raised). */
static int axis_update(Axis *A, int velocity, double z, double var)
{
    double c0, c1, c2, y, s;
    if (!velocity) {
        c0 = A->P00; c1 = A->P01; c2 = A->P02;
        y = z - A->p;
        s = c0 + var;
    } else {
        c0 = A->P01; c1 = A->P11; c2 = A->P12;
        y = z - A->v;
        s = c1 + var;
    }
    if (s == 0.0) {
        PyErr_SetString(PyExc_ZeroDivisionError, "float division by zero");
        return -1;
    }
    const double k0 = c0 / s, k1 = c1 / s, k2 = c2 / s;
    A->p += k0 * y;
    A->v += k1 * y;
    A->b += k2 * y;
    A->P00 -= k0 * c0;
    A->P01 -= k0 * c1;
    A->P02 -= k0 * c2;
    A->P11 -= k1 * c1;
    A->P12 -= k1 * c2;
    A->P22 -= k2 * c2;
    return 0;
}

static const int axis_attrs[10] = {A_P, A_V, A_B, A_P00, A_P01, A_P02, A_P11, A_P12, A_P22, A_T_COV};

/* ---------------------------------------------------------------------------------------------------------
 * Module functions.
 */

/* AxisKalman.propagate(now), .update(POSITION, z_pos, var_pos) and (with_vel) .update(VELOCITY, z_vel, var_vel)
 * on the Python axis; its slots are written only when every step succeeded. */
static int fuse_axis(PyObject *axis, double now, double z_pos, double var_pos, int with_vel, double z_vel,
                     double var_vel)
{
    double v[10], qa, qb;
    const Layout *L = layout_of(axis);
    for (int i = 0; i < 10; i++) {
        if (get_d(axis, L, axis_attrs[i], &v[i]) < 0) return -1;
    }
    if (get_d(axis, L, A_ACCEL_PSD, &qa) < 0 || get_d(axis, L, A_BIAS_PSD, &qb) < 0) return -1;
    Axis A = {v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9]};
    axis_propagate(&A, qa, qb, now);
    if (axis_update(&A, 0, z_pos, var_pos) < 0 || (with_vel && axis_update(&A, 1, z_vel, var_vel) < 0)) {
        return -1;
    }
    const double out[10] = {A.p, A.v, A.b, A.P00, A.P01, A.P02, A.P11, A.P12, A.P22, A.t_cov};
    for (int i = 0; i < 10; i++) {
        if (set_d(axis, L, axis_attrs[i], out[i]) < 0) return -1;
    }
    return 0;
}

static PyObject *py_fuse(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    double now, z_pos, var_pos, z_vel = 0.0, var_vel;
    if (nargs != 6) {
        PyErr_Format(PyExc_TypeError, "fuse() takes 6 arguments (axis, now, z_pos, var_pos, z_vel, var_vel), "
                     "%zd given", nargs);
        return NULL;
    }
    const int with_vel = args[4] != Py_None;
    if (to_double(args[1], "now", &now) < 0 || to_double(args[2], "z_pos", &z_pos) < 0
        || to_double(args[3], "var_pos", &var_pos) < 0 || (with_vel && to_double(args[4], "z_vel", &z_vel) < 0)
        || to_double(args[5], "var_vel", &var_vel) < 0) {
        return NULL;
    }
    if (fuse_axis(args[0], now, z_pos, var_pos, with_vel, z_vel, var_vel) < 0) return NULL;
    Py_RETURN_NONE;
}

static PyObject *py_mahony_update(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    double dt, fw[3];
    if (nargs != 4) {
        PyErr_Format(PyExc_TypeError, "mahony_update() takes 4 arguments (att, gyro, accel, dt), %zd given",
                     nargs);
        return NULL;
    }
    if (to_double(args[3], "dt", &dt) < 0 || mahony(args[0], args[1], args[2], dt, fw) < 0) return NULL;
    return tuple3(fw[0], fw[1], fw[2]);
}

static PyObject *py_imu_step(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    double dt, gravity, fw[3];
    if (nargs != 8) {
        PyErr_Format(PyExc_TypeError, "imu_step() takes 8 arguments (att, gyro, accel, dt, gravity, up, east, "
                     "north), %zd given", nargs);
        return NULL;
    }
    PyObject *up = args[5], *east = args[6], *north = args[7];
    if ((east == Py_None) != (north == Py_None)) {
        PyErr_SetString(PyExc_TypeError, "east and north must both be axes or both be None");
        return NULL;
    }
    if (to_double(args[3], "dt", &dt) < 0 || to_double(args[4], "gravity", &gravity) < 0) return NULL;
    if (mahony(args[0], args[1], args[2], dt, fw) < 0) return NULL;
    const double az = fw[2] - gravity;
    if (axis_predict(up, az, dt) < 0) return NULL;
    if (east != Py_None && (axis_predict(east, fw[0], dt) < 0 || axis_predict(north, fw[1], dt) < 0)) return NULL;
    return tuple3(fw[0], fw[1], az);
}

/* sim.rotation.euler_from_quat of (w, x, y, z). */
static PyObject *euler_tuple(double w, double x, double y, double z)
{
    const double roll = pymath_atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y));
    const double sinp = 2.0 * (w * y - z * x);
    /* max(-1.0, min(1.0, sinp)) as Python's min and max pick (a NaN compares false). */
    double clipped = sinp < 1.0 ? sinp : 1.0;
    clipped = clipped > -1.0 ? clipped : -1.0;
    const double pitch = asin(clipped);
    const double yaw = pymath_atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
    return tuple3(roll, pitch, yaw);
}

static PyObject *py_euler_from_quat(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    static const char *const names[4] = {"w", "x", "y", "z"};
    double v[4];
    if (nargs != 4) {
        PyErr_Format(PyExc_TypeError, "euler_from_quat() takes 4 arguments (w, x, y, z), %zd given", nargs);
        return NULL;
    }
    for (int i = 0; i < 4; i++) {
        if (to_double(args[i], names[i], &v[i]) < 0) return NULL;
    }
    return euler_tuple(v[0], v[1], v[2], v[3]);
}

static PyObject *py_estimate_vectors(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    double p[3], v[3], b[3], acc[3], w, x, y, z, ex, ey;
    if (nargs != 5) {
        PyErr_Format(PyExc_TypeError, "estimate_vectors() takes 5 arguments (east, north, up, att, acc), %zd "
                     "given", nargs);
        return NULL;
    }
    for (int i = 0; i < 3; i++) {
        const Layout *L = layout_of(args[i]);
        if (get_d(args[i], L, A_P, &p[i]) < 0 || get_d(args[i], L, A_V, &v[i]) < 0 || get_d(args[i], L, A_B, &b[i]) < 0) {
            return NULL;
        }
    }
    PyObject *att = args[3];
    const Layout *L = layout_of(att);
    if (get_d(att, L, A_QW, &w) < 0 || get_d(att, L, A_QX, &x) < 0 || get_d(att, L, A_QY, &y) < 0
        || get_d(att, L, A_QZ, &z) < 0 || get_d(att, L, A_ERR_X, &ex) < 0 || get_d(att, L, A_ERR_Y, &ey) < 0
        || read3(args[4], "acc", acc) < 0) {
        return NULL;
    }
    PyObject *out = PyTuple_New(5);
    if (out == NULL) return NULL;
    PyObject *items[5] = {tuple3(p[0], p[1], p[2]), tuple3(v[0], v[1], v[2]),
                          tuple3(acc[0] - b[0], acc[1] - b[1], acc[2] - b[2]), euler_tuple(w, x, y, z),
                          PyFloat_FromDouble(ex * ex + ey * ey)};
    for (int i = 0; i < 5; i++) {
        if (items[i] == NULL) {
            for (int j = 0; j < 5; j++) Py_XDECREF(items[j]);
            Py_DECREF(out);
            return NULL;
        }
    }
    for (int i = 0; i < 5; i++) PyTuple_SET_ITEM(out, i, items[i]);
    return out;
}

/* ---------------------------------------------------------------------------------------------------------
 * Estimator.update for the ticks that need no Python code (all but the alignment's and a few rare ones):
 * see py_update.
 */

/* AttitudeFilter.mag_update(field) with field_angle and sim.rotation.rotation_matrix, line by line. */
static int mag_update(PyObject *att, PyObject *field_seq)
{
    double w, x, y, z, mag_angle, mag_weight, m[3];
    const Layout *L = layout_of(att);
    if (get_d(att, L, A_QW, &w) < 0 || get_d(att, L, A_QX, &x) < 0 || get_d(att, L, A_QY, &y) < 0
        || get_d(att, L, A_QZ, &z) < 0 || get_d(att, L, A_MAG_ANGLE, &mag_angle) < 0
        || get_d(att, L, A_MAG_WEIGHT, &mag_weight) < 0 || read3(field_seq, "field", m) < 0) {
        return -1;
    }
    const double r00 = 1.0 - 2.0 * (y * y + z * z), r01 = 2.0 * (x * y - w * z), r02 = 2.0 * (x * z + w * y);
    const double r10 = 2.0 * (x * y + w * z), r11 = 1.0 - 2.0 * (x * x + z * z), r12 = 2.0 * (y * z - w * x);
    const double wx = r00 * m[0] + r01 * m[1] + r02 * m[2];
    const double wy = r10 * m[0] + r11 * m[1] + r12 * m[2];
    const double err = wx * wx + wy * wy <= 1e-18 ? 0.0 : pymath_wrap_pi(mag_angle - pymath_atan2(wy, wx));
    return set_d(att, L, A_YAW_ERR, mag_weight * err);
}

/* A new NavEstimate of cls from its eight fields (new references, stolen even on failure). A class whose
 * layout allows it (Layout.fill: a slotted dataclass without __post_init__, the generated __init__ only
 * assigns) is allocated and its slots filled directly, as its __init__ would; any other is called. */
static PyObject *make_estimate(PyObject *cls, PyObject **items)
{
    static const int order[8] = {A_POS, A_VEL, A_ACC, A_EULER, A_RATES, A_ATTITUDE_OK, A_ALTITUDE_OK,
                                 A_POSITION_OK};
    PyObject *obj = NULL;
    for (int i = 0; i < 8; i++) {
        if (items[i] == NULL) goto done;
    }
    const Layout *L = PyType_Check(cls) ? layout_of_type((PyTypeObject *)cls) : NULL;
    if (L != NULL && L->fill) {
        PyTypeObject *tp = (PyTypeObject *)cls;
        obj = tp->tp_alloc(tp, 0);
        if (obj == NULL) goto done;
        for (int i = 0; i < 8; i++) {
            *(PyObject **)((char *)obj + L->offset[order[i]]) = items[i];
            items[i] = NULL;
        }
    } else {
        obj = PyObject_Vectorcall(cls, items, 8, NULL);
    }
done:
    for (int i = 0; i < 8; i++) Py_XDECREF(items[i]);
    return obj;
}

/* The constants of the GPS tick, from the Python modules that define them (set by constants(); until then
 * update declines every tick with a GPS sample). */
static struct {
    int set;
    double gps_height_tau;   /* vfc.estimator.estimator.GPS_HEIGHT_TAU */
    double wgs84_a, wgs84_e2;   /* sim.geodesy.WGS84_A, WGS84_E2 */
    PyObject *fix_3d;        /* sim.sensors.GpsFix.FIX_3D */
} K;

/* libm's sin and cos called one by one as Python's math module does (GCC would otherwise merge a sin and a
 * cos of the same angle into one sincos call, which need not round alike). */
static double (*volatile libm_sin)(double) = sin;
static double (*volatile libm_cos)(double) = cos;

/* Exactly n real numbers from a tuple (anything else: -1, an exception naming it). */
static int read_tuple(PyObject *t, Py_ssize_t n, const char *name, double *out)
{
    if (!PyTuple_Check(t) || PyTuple_GET_SIZE(t) != n) {
        PyErr_Format(PyExc_TypeError, "%s must be a tuple of %zd numbers, not %.100s", name, n, Py_TYPE(t)->tp_name);
        return -1;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        if (to_double(PyTuple_GET_ITEM(t, i), name, &out[i]) < 0) return -1;
    }
    return 0;
}

/* LocalTangentPlane.enu_from_geodetic with sim.geodesy.geodetic_to_ecef, line by line: c = ltp._c
 * (sin lat, cos lat, sin lon, cos lon of home), o = ltp._o (home in ECEF). */
static void enu_from_geodetic(const double *c, const double *o, double lat_deg, double lon_deg, double alt,
                              double *enu)
{
    const double deg = Py_MATH_PI / 180.0;   /* math.radians */
    const double lat = lat_deg * deg, lon = lon_deg * deg;
    const double slat = libm_sin(lat), clat = libm_cos(lat);
    const double n = K.wgs84_a / sqrt(1.0 - K.wgs84_e2 * slat * slat);
    const double r = (n + alt) * clat;
    const double x = r * libm_cos(lon), y = r * libm_sin(lon), z = (n * (1.0 - K.wgs84_e2) + alt) * slat;
    const double dx = x - o[0], dy = y - o[1], dz = z - o[2];
    const double t = c[3] * dx + c[2] * dy;
    enu[0] = -c[2] * dx + c[3] * dy;
    enu[1] = -c[0] * t + c[1] * dz;
    enu[2] = c[1] * t + c[0] * dz;
}

static PyObject *py_constants(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    double tau, a, e2;
    if (nargs != 4) {
        PyErr_Format(PyExc_TypeError, "constants() takes 4 arguments (gps_height_tau, wgs84_a, wgs84_e2, "
                     "fix_3d), %zd given", nargs);
        return NULL;
    }
    if (to_double(args[0], "gps_height_tau", &tau) < 0 || to_double(args[1], "wgs84_a", &a) < 0
        || to_double(args[2], "wgs84_e2", &e2) < 0) {
        return NULL;
    }
    Py_INCREF(args[3]);
    Py_XSETREF(K.fix_3d, args[3]);
    K.gps_height_tau = tau;
    K.wgs84_a = a;
    K.wgs84_e2 = e2;
    K.set = 1;
    Py_RETURN_NONE;
}

enum { H_CONFIG, H_ATT, H_UP, H_EAST, H_NORTH, H_WATCH, H_BARO_REF, H_FIELD, H_ACC_IN, H_T, H_LTP, H_LTP_C, H_LTP_O, H_GPS_VELOCITY, H_GPS_REF, H_GPS_PREV,
       H_NEW_REF, H_NEW_PREV, H_COUNT };

/* Estimator.update(readings, dt) (vfc/estimator/estimator.py), the whole tick, for the ticks it can take:
 * an IMU sample, the alignment not ending on this tick; a barometer sample only once aligned, referenced
 * and fresh; a magnetometer sample only once the heading is set; a 3D fix only within gps_timeout of the
 * last (not the re-initialisation after a gap) and once constants() was called. Returns the new estimate
 * (and has set est.estimate), or None, having read but changed nothing, for a tick Estimator.update must
 * take. The samples as the readings hold them: gyro and accel of the IMU sample (NULL: no IMU sample), and
 * the barometer, GPS and magnetometer samples or None (borrowed references). */
static PyObject *update_samples(PyObject *est, PyObject *gyro, PyObject *accel, PyObject *baro, PyObject *gps,
                                PyObject *mag, double dt, PyObject *cls)
{
    PyObject *h[H_COUNT] = {NULL};
    PyObject *result = NULL;
    if (!(dt > 0.0)) Py_RETURN_NONE;   /* Estimator.update raises */
    const Layout *LE = layout_of(est);
    const int initialised = get_truth(est, LE, A_INITIALISED);
    if (initialised <= 0) {
        if (initialised < 0) return NULL;
        Py_RETURN_NONE;                /* the first IMU sample resets: Python */
    }
    if (gyro == NULL || (gps != Py_None && !K.set)) goto decline;
    double time, gain_switch, comp_until, err_limit2;
    if (get_d(est, LE, A_TIME, &time) < 0 || get_d(est, LE, A_GAIN_SWITCH, &gain_switch) < 0
        || get_d(est, LE, A_COMP_UNTIL, &comp_until) < 0 || get_d(est, LE, A_ERR_LIMIT2, &err_limit2) < 0) {
        goto done;
    }
    const double t = time + dt;
    if (t >= gain_switch) goto decline;   /* finish_alignment */
    const int live = get_truth(est, LE, A_LIVE), heading_set = get_truth(est, LE, A_HEADING_SET);
    if (live < 0 || heading_set < 0) goto done;
    if (mag != Py_None && !heading_set) goto decline;   /* align_heading */
    if ((h[H_CONFIG] = get_o(est, LE, A_CONFIG)) == NULL || (h[H_WATCH] = get_o(est, LE, A_WATCH)) == NULL
        || (h[H_BARO_REF] = get_o(est, LE, A_BARO_REF)) == NULL || (h[H_ATT] = get_o(est, LE, A_ATTITUDE)) == NULL
        || (h[H_UP] = get_o(est, LE, A_UP)) == NULL || (h[H_EAST] = get_o(est, LE, A_EAST)) == NULL
        || (h[H_NORTH] = get_o(est, LE, A_NORTH)) == NULL) {
        goto done;
    }
    PyObject *config = h[H_CONFIG], *watch = h[H_WATCH], *att = h[H_ATT], *up = h[H_UP], *east = h[H_EAST],
             *north = h[H_NORTH];
    const Layout *LC = layout_of(config), *LW = layout_of(watch);
    double gravity, imu_timeout, baro_timeout, gps_timeout, mag_timeout, coast_time, att_ok_time, baro_std;
    double w_baro, w_fix, w_mag, baro_ref = 0.0, altitude = 0.0;
    if (get_d(config, LC, A_GRAVITY, &gravity) < 0 || get_d(config, LC, A_IMU_TIMEOUT, &imu_timeout) < 0
        || get_d(config, LC, A_BARO_TIMEOUT, &baro_timeout) < 0 || get_d(config, LC, A_GPS_TIMEOUT, &gps_timeout) < 0
        || get_d(config, LC, A_MAG_TIMEOUT, &mag_timeout) < 0 || get_d(config, LC, A_COAST_TIME, &coast_time) < 0
        || get_d(config, LC, A_ATT_OK_TIME, &att_ok_time) < 0 || get_d(config, LC, A_BARO_STD, &baro_std) < 0
        || get_d(watch, LW, A_BARO, &w_baro) < 0 || get_d(watch, LW, A_FIX, &w_fix) < 0) {
        goto done;
    }
    if (get_d(watch, LW, A_MAG, &w_mag) < 0) goto done;
    const int have_ref = h[H_BARO_REF] != Py_None;
    if (have_ref && to_double(h[H_BARO_REF], "_baro_ref", &baro_ref) < 0) goto done;
    if (baro != Py_None) {
        /* aligning (zeroing, ZUPT), the first sample or the first after an outage (re-referencing): Python */
        if (gain_switch != Py_HUGE_VAL || !have_ref || t - w_baro > baro_timeout) goto decline;
        if (get_d(baro, layout_of(baro), A_ALTITUDE, &altitude) < 0) goto done;
    }
    if (mag != Py_None && (h[H_FIELD] = get_o(mag, layout_of(mag), A_FIELD_GAUSS)) == NULL) goto done;

    /* A 3D fix: _gps_update, unless it re-initialises the horizontal filters after a gap (Python). */
    int fix = 0;
    double llh[3], gvel[3], eph = 0.0, epv = 0.0, gps_vel_std = 0.0, ltp_c[4], ltp_o[3], ref[2], prev[3];
    int have_gps_ref = 0, have_prev = 0, accel_comp = 0;
    if (gps != Py_None) {
        const Layout *LG = layout_of(gps);
        PyObject *fix_type = get_o(gps, LG, A_FIX_TYPE);
        if (fix_type == NULL) goto done;
        fix = PyObject_RichCompareBool(fix_type, K.fix_3d, Py_GE);
        Py_DECREF(fix_type);
        if (fix < 0) goto done;
    }
    if (fix) {
        if (t - w_fix > gps_timeout) goto decline;
        const Layout *LG = layout_of(gps);
        if ((h[H_LTP] = get_o(est, LE, A_LTP)) == NULL) goto done;
        const Layout *LT = layout_of(h[H_LTP]);
        if ((h[H_LTP_C] = get_o(h[H_LTP], LT, A_LTP_C)) == NULL || (h[H_LTP_O] = get_o(h[H_LTP], LT, A_LTP_O)) == NULL
            || read_tuple(h[H_LTP_C], 4, "_ltp._c", ltp_c) < 0 || read_tuple(h[H_LTP_O], 3, "_ltp._o", ltp_o) < 0
            || get_d(gps, LG, A_LAT_DEG, &llh[0]) < 0 || get_d(gps, LG, A_LON_DEG, &llh[1]) < 0
            || get_d(gps, LG, A_ALT_M, &llh[2]) < 0 || get_d(gps, LG, A_EPH, &eph) < 0
            || get_d(gps, LG, A_EPV, &epv) < 0 || (h[H_GPS_VELOCITY] = get_o(gps, LG, A_VELOCITY)) == NULL
            || read3(h[H_GPS_VELOCITY], "velocity", gvel) < 0 || get_d(config, LC, A_GPS_VEL_STD, &gps_vel_std) < 0
            || (accel_comp = get_truth(config, LC, A_ACCEL_COMP)) < 0
            || (h[H_GPS_REF] = get_o(est, LE, A_GPS_HEIGHT_REF)) == NULL
            || (h[H_GPS_PREV] = get_o(est, LE, A_GPS_VEL)) == NULL) {
            goto done;
        }
        have_gps_ref = h[H_GPS_REF] != Py_None;
        have_prev = h[H_GPS_PREV] != Py_None;
        if ((have_gps_ref && read_tuple(h[H_GPS_REF], 2, "_gps_height_ref", ref) < 0)
            || (have_prev && read_tuple(h[H_GPS_PREV], 3, "_gps_vel", prev) < 0)) {
            goto done;
        }
    }

    /* The tick, in Estimator.update's order. */
    double fw[3];
    if ((h[H_T] = PyFloat_FromDouble(t)) == NULL || set_o(est, LE, A_TIME, h[H_T]) < 0
        || mahony(att, gyro, accel, dt, fw) < 0) {
        goto done;
    }
    const double az = fw[2] - gravity;
    if (axis_predict(up, az, dt) < 0 || (live && (axis_predict(east, fw[0], dt) < 0
                                                  || axis_predict(north, fw[1], dt) < 0))) {
        goto done;
    }
    if ((h[H_ACC_IN] = tuple3(fw[0], fw[1], az)) == NULL || set_o(est, LE, A_ACC_IN, h[H_ACC_IN]) < 0
        || set_o(watch, LW, A_IMU, h[H_T]) < 0) {
        goto done;
    }
    const Layout *LA = layout_of(att);
    if (t > comp_until && (set_d(att, LA, A_COMP_X, 0.0) < 0 || set_d(att, LA, A_COMP_Y, 0.0) < 0
                           || set_d(est, LE, A_COMP_UNTIL, Py_HUGE_VAL) < 0)) {
        goto done;
    }
    if (baro != Py_None) {   /* _baro_update: no zeroing, no re-referencing (declined above) */
        w_baro = t;
        if (set_o(watch, LW, A_BARO, h[H_T]) < 0
            || fuse_axis(up, t, altitude - baro_ref, pow(baro_std, 2.0), 0, 0.0, 0.0) < 0) {
            goto done;
        }
    }
    if (fix) {   /* _gps_update and _gps_height, the gap within gps_timeout */
        double enu[3];
        enu_from_geodetic(ltp_c, ltp_o, llh[0], llh[1], llh[2], enu);
        const double ve = gvel[0], vn = gvel[1];
        const double pos_var = eph * eph, vel_var = gps_vel_std * gps_vel_std;
        w_fix = t;
        if (set_o(watch, LW, A_FIX, h[H_T]) < 0
            || fuse_axis(east, t, enu[0], pos_var, 1, ve, vel_var) < 0
            || fuse_axis(north, t, enu[1], pos_var, 1, vn, vel_var) < 0 || set_o(est, LE, A_LIVE, Py_True) < 0) {
            goto done;
        }
        if (t - w_baro <= baro_timeout || !have_gps_ref) {   /* learn the GPS height's offset */
            double up_p;
            if (get_d(up, layout_of(up), A_P, &up_p) < 0) goto done;
            double offset = enu[2] - up_p;
            if (have_gps_ref) {
                const double f = (t - ref[0]) / K.gps_height_tau;
                offset = ref[1] + (offset - ref[1]) * (f < 1.0 ? f : 1.0);   /* min(1.0, f) */
            }
            PyObject *off = PyFloat_FromDouble(offset);
            if (off == NULL) goto done;
            h[H_NEW_REF] = PyTuple_Pack(2, h[H_T], off);
            Py_DECREF(off);
            if (h[H_NEW_REF] == NULL || set_o(est, LE, A_GPS_HEIGHT_REF, h[H_NEW_REF]) < 0) goto done;
        } else if (fuse_axis(up, t, enu[2] - ref[1], epv * epv, 1, gvel[2], vel_var) < 0) {   /* no barometer */
            goto done;
        }
        if (accel_comp && have_prev && t > prev[0] && gain_switch == Py_HUGE_VAL) {
            const double interval = t - prev[0];
            if (set_d(att, LA, A_COMP_X, (ve - prev[1]) / interval) < 0
                || set_d(att, LA, A_COMP_Y, (vn - prev[2]) / interval) < 0
                || set_d(est, LE, A_COMP_UNTIL, t + 1.5 * interval) < 0) {
                goto done;
            }
        }
        h[H_NEW_PREV] = Py_BuildValue("(Odd)", h[H_T], ve, vn);
        if (h[H_NEW_PREV] == NULL || set_o(est, LE, A_GPS_VEL, h[H_NEW_PREV]) < 0) goto done;
    } else if (t - w_fix > gps_timeout) {   /* _gps_lost */
        if (set_o(est, LE, A_GPS_VEL, Py_None) < 0) goto done;
        if (live && t - w_fix > coast_time) {
            if (set_o(est, LE, A_LIVE, Py_False) < 0 || set_d(east, layout_of(east), A_V, 0.0) < 0
                || set_d(north, layout_of(north), A_V, 0.0) < 0) {
                goto done;
            }
        }
    }
    if (mag != Py_None) {
        if (set_o(watch, LW, A_MAG, h[H_T]) < 0 || mag_update(att, h[H_FIELD]) < 0) goto done;
    } else {
        double yaw_err;
        if (get_d(att, LA, A_YAW_ERR, &yaw_err) < 0) goto done;
        if (yaw_err != 0.0 && t - w_mag > mag_timeout && set_d(att, LA, A_YAW_ERR, 0.0) < 0) goto done;
    }

    /* _publish: pos and vel from the axes' attributes (their own float objects where those are object slots) */
    double b[3], w, x, y, z, ex, ey;
    if (get_d(att, LA, A_QW, &w) < 0 || get_d(att, LA, A_QX, &x) < 0 || get_d(att, LA, A_QY, &y) < 0
        || get_d(att, LA, A_QZ, &z) < 0 || get_d(att, LA, A_ERR_X, &ex) < 0 || get_d(att, LA, A_ERR_Y, &ey) < 0) {
        goto done;
    }
    PyObject *axes[3] = {east, north, up};
    PyObject *pos = PyTuple_New(3), *vel = PyTuple_New(3);
    if (pos == NULL || vel == NULL) {
        Py_XDECREF(pos);
        Py_XDECREF(vel);
        goto done;
    }
    for (int i = 0; i < 3; i++) {
        const Layout *L = layout_of(axes[i]);
        PyObject *pi = get_o(axes[i], L, A_P), *vi = pi == NULL ? NULL : get_o(axes[i], L, A_V);
        if (pi != NULL) PyTuple_SET_ITEM(pos, i, pi);
        if (vi != NULL) PyTuple_SET_ITEM(vel, i, vi);
        if (vi == NULL || get_d(axes[i], L, A_B, &b[i]) < 0) {
            Py_DECREF(pos);
            Py_DECREF(vel);
            goto done;
        }
    }
    const double err2 = ex * ex + ey * ey;
    const int attitude_ok = heading_set && t >= att_ok_time && t - t <= imu_timeout && err2 < err_limit2;
    const int altitude_ok = have_ref && t - w_baro <= baro_timeout;
    const int position_ok = t - w_fix <= gps_timeout;
    PyObject *items[8] = {pos, vel, tuple3(fw[0] - b[0], fw[1] - b[1], az - b[2]), euler_tuple(w, x, y, z),
                          get_o(att, LA, A_RATES), PyBool_FromLong(attitude_ok), PyBool_FromLong(altitude_ok),
                          PyBool_FromLong(position_ok)};
    result = make_estimate(cls, items);
    if (result != NULL && set_o(est, LE, A_ESTIMATE, result) < 0) Py_CLEAR(result);
    goto done;
decline:
    result = Py_NewRef(Py_None);
done:
    for (int i = 0; i < H_COUNT; i++) Py_XDECREF(h[i]);
    return result;
}

/* update(est, readings, dt, estimate_class): update_samples with the samples of one SensorReadings. */
static PyObject *py_update(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    PyObject *h[6] = {NULL};
    PyObject *result = NULL;
    double dt;
    if (nargs != 4) {
        PyErr_Format(PyExc_TypeError, "update() takes 4 arguments (est, readings, dt, estimate_class), %zd given",
                     nargs);
        return NULL;
    }
    PyObject *est = args[0], *readings = args[1], *cls = args[3];
    if (to_double(args[2], "dt", &dt) < 0) return NULL;
    if (!(dt > 0.0)) Py_RETURN_NONE;   /* Estimator.update raises */
    const Layout *LR = layout_of(readings);
    if ((h[0] = get_o(readings, LR, A_IMU)) == NULL || (h[1] = get_o(readings, LR, A_GPS)) == NULL
        || (h[2] = get_o(readings, LR, A_BARO)) == NULL || (h[3] = get_o(readings, LR, A_MAG)) == NULL) {
        goto done;
    }
    if (h[0] != Py_None) {
        const Layout *LI = layout_of(h[0]);
        if ((h[4] = get_o(h[0], LI, A_GYRO)) == NULL || (h[5] = get_o(h[0], LI, A_ACCEL)) == NULL) goto done;
    }
    result = update_samples(est, h[4], h[5], h[2], h[1], h[3], dt, cls);
done:
    for (int i = 0; i < 6; i++) Py_XDECREF(h[i]);
    return result;
}

/* ---------------------------------------------------------------------------------------------------------
 * The C API for other extensions (vfc/_estimator_api.h).
 */
static VfcEstimatorAPI estimator_api = {VFC_ESTIMATOR_API_VERSION, update_samples};

/* ---------------------------------------------------------------------------------------------------------
 * AttitudeState and AxisState: the filters' numbers as C doubles (T_DOUBLE members), the bases of
 * AttitudeFilter and AxisKalman when this module is built. Python reads and writes them as float attributes
 * (a double holds a float exactly); the functions above read and write them without a float object.
 */
typedef struct {
    PyObject_HEAD
    PyObject *rates;          /* AttitudeState's one object member (AxisState leaves it NULL) */
    double d[18];
} State;

#define DBL(name, i) {name, T_DOUBLE, offsetof(State, d) + (i) * sizeof(double), 0, NULL}
static PyMemberDef attitude_members[] = {
    DBL("bx", 0), DBL("by", 1), DBL("bz", 2), DBL("comp_x", 3), DBL("comp_y", 4), DBL("err_x", 5),
    DBL("err_y", 6), DBL("gate_scale", 7), DBL("gravity", 8), DBL("ki", 9), DBL("kp", 10), DBL("mag_angle", 11),
    DBL("mag_weight", 12), DBL("qw", 13), DBL("qx", 14), DBL("qy", 15), DBL("qz", 16), DBL("yaw_err", 17),
    {"rates", T_OBJECT_EX, offsetof(State, rates), 0, NULL},
    {NULL, 0, 0, 0, NULL},
};
static PyMemberDef axis_members[] = {
    DBL("P00", 0), DBL("P01", 1), DBL("P02", 2), DBL("P11", 3), DBL("P12", 4), DBL("P22", 5),
    DBL("accel_psd", 6), DBL("b", 7), DBL("bias_psd", 8), DBL("p", 9), DBL("t_cov", 10), DBL("v", 11),
    {NULL, 0, 0, 0, NULL},
};
#undef DBL

static void state_dealloc(PyObject *self)
{
    PyTypeObject *tp = Py_TYPE(self);
    Py_CLEAR(((State *)self)->rates);
    tp->tp_free(self);
    Py_DECREF(tp);   /* a heap type's instance holds a reference to it */
}

/* The members of self's C base (AttitudeState or AxisState). */
static const PyMemberDef *state_members(PyObject *self, PyObject *attitude_type)
{
    return PyObject_TypeCheck(self, (PyTypeObject *)attitude_type) ? attitude_members : axis_members;
}

static PyObject *attitude_type, *axis_type;

/* __getstate__: the members' values (copy, deepcopy and pickle; the subclasses add no slots). */
static PyObject *state_getstate(PyObject *self, PyObject *unused)
{
    const PyMemberDef *m = state_members(self, attitude_type);
    PyObject *out = PyDict_New();
    if (out == NULL) return NULL;
    for (; m->name != NULL; m++) {
        PyObject *v = PyObject_GetAttrString(self, m->name);
        if (v == NULL) {
            if (!PyErr_ExceptionMatches(PyExc_AttributeError)) {
                Py_DECREF(out);
                return NULL;
            }
            PyErr_Clear();   /* an unset object member */
            continue;
        }
        int rc = PyDict_SetItemString(out, m->name, v);
        Py_DECREF(v);
        if (rc < 0) {
            Py_DECREF(out);
            return NULL;
        }
    }
    return out;
}

static PyObject *state_setstate(PyObject *self, PyObject *state)
{
    if (!PyDict_Check(state)) {
        PyErr_Format(PyExc_TypeError, "state must be a dict, not %.100s", Py_TYPE(state)->tp_name);
        return NULL;
    }
    PyObject *key, *value;
    Py_ssize_t pos = 0;
    while (PyDict_Next(state, &pos, &key, &value)) {
        if (PyObject_SetAttr(self, key, value) < 0) return NULL;
    }
    Py_RETURN_NONE;
}

static PyMethodDef state_methods[] = {
    {"__getstate__", state_getstate, METH_NOARGS, "The members' values, by name."},
    {"__setstate__", state_setstate, METH_O, "Set the members from __getstate__'s dict."},
    {NULL, NULL, 0, NULL},
};

static PyType_Slot attitude_slots[] = {
    {Py_tp_doc, "AttitudeFilter's numbers as C doubles (vfc.estimator.attitude)."},
    {Py_tp_new, PyType_GenericNew}, {Py_tp_dealloc, state_dealloc}, {Py_tp_members, attitude_members},
    {Py_tp_methods, state_methods}, {0, NULL},
};
static PyType_Slot axis_slots[] = {
    {Py_tp_doc, "AxisKalman's numbers as C doubles (vfc.estimator.kalman)."},
    {Py_tp_new, PyType_GenericNew}, {Py_tp_dealloc, state_dealloc}, {Py_tp_members, axis_members},
    {Py_tp_methods, state_methods}, {0, NULL},
};
static PyType_Spec attitude_spec = {"vfc._estimator.AttitudeState", sizeof(State), 0,
                                    Py_TPFLAGS_DEFAULT | Py_TPFLAGS_BASETYPE, attitude_slots};
static PyType_Spec axis_spec = {"vfc._estimator.AxisState", sizeof(State), 0,
                                Py_TPFLAGS_DEFAULT | Py_TPFLAGS_BASETYPE, axis_slots};

static PyMethodDef module_methods[] = {
    {"mahony_update", (PyCFunction)(void (*)(void))py_mahony_update, METH_FASTCALL,
     "mahony_update(att, gyro, accel, dt) -> (fwx, fwy, fwz)\n\n"
     "AttitudeFilter.update(gyro, accel, dt) on the AttitudeFilter att, in C."},
    {"imu_step", (PyCFunction)(void (*)(void))py_imu_step, METH_FASTCALL,
     "imu_step(att, gyro, accel, dt, gravity, up, east, north) -> (ax, ay, az)\n\n"
     "AttitudeFilter.update on att, then AxisKalman.predict(a_i, dt) on up (and east, north unless None)\n"
     "with the world-frame kinematic acceleration a = R f - gravity e_z, which it returns."},
    {"euler_from_quat", (PyCFunction)(void (*)(void))py_euler_from_quat, METH_FASTCALL,
     "euler_from_quat(w, x, y, z) -> (roll, pitch, yaw)\n\nsim.rotation.euler_from_quat in C."},
    {"estimate_vectors", (PyCFunction)(void (*)(void))py_estimate_vectors, METH_FASTCALL,
     "estimate_vectors(east, north, up, att, acc) -> (pos, vel, acc - bias, euler, err_x^2 + err_y^2)\n\n"
     "The vectors of Estimator._publish from the three axes, the attitude filter and the last world-frame\n"
     "kinematic acceleration."},
    {"update", (PyCFunction)(void (*)(void))py_update, METH_FASTCALL,
     "update(est, readings, dt, estimate_class) -> estimate or None\n\n"
     "Estimator.update(readings, dt) on the Estimator est, the whole tick in C, for the ticks it can take\n"
     "(an IMU sample and no GPS sample; see vfc.estimator.fastpath); None, nothing changed, for the others."},
    {"constants", (PyCFunction)(void (*)(void))py_constants, METH_FASTCALL,
     "constants(gps_height_tau, wgs84_a, wgs84_e2, fix_3d) -> None\n\n"
     "The Python constants update needs for a tick with a GPS sample (until given, it declines those)."},
    {"fuse", (PyCFunction)(void (*)(void))py_fuse, METH_FASTCALL,
     "fuse(axis, now, z_pos, var_pos, z_vel, var_vel) -> None\n\n"
     "AxisKalman.propagate(now), .update(POSITION, z_pos, var_pos) and, unless z_vel is None,\n"
     ".update(VELOCITY, z_vel, var_vel) on the AxisKalman axis, in C."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef estimator_module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "vfc._estimator",
    .m_doc = "Compiled per-IMU-sample work of the estimator (see vfc.estimator.fastpath).",
    .m_size = -1,
    .m_methods = module_methods,
};

PyMODINIT_FUNC PyInit__estimator(void)
{
    for (int i = 0; i < A_COUNT; i++) {
        if (attr[i] == NULL && (attr[i] = PyUnicode_InternFromString(attr_text[i])) == NULL) return NULL;
    }
    PyObject *m = PyModule_Create(&estimator_module);
    if (m == NULL) return NULL;
    if ((attitude_type = PyType_FromSpec(&attitude_spec)) == NULL || (axis_type = PyType_FromSpec(&axis_spec)) == NULL
        || PyModule_AddObjectRef(m, "AttitudeState", attitude_type) < 0
        || PyModule_AddObjectRef(m, "AxisState", axis_type) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    PyObject *capsule = PyCapsule_New(&estimator_api, VFC_ESTIMATOR_API_NAME, NULL);
    if (capsule == NULL || PyModule_AddObjectRef(m, "_C_API", capsule) < 0) {
        Py_XDECREF(capsule);
        Py_DECREF(m);
        return NULL;
    }
    Py_DECREF(capsule);
    return m;
}
