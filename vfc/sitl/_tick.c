/* vfc.sitl._tick: a controller tick's sensing, estimate and attitude law in one C call, the Python's arithmetic.
 *
 *   imu_tick(kernel, imu, baro, gps, mag, tick, t, est, dt, law, target, classes)
 *       -> (readings, estimate or None, rotor commands or None), or None
 *   constants(p0, t0, lapse, tropopause, exponent, p11, h_strat, wgs84_a, wgs84_b, wgs84_e2, wgs84_ep2,
 *             fix_3d)   sim.sensors' ISA, sim.geodesy's WGS-84 and GpsFix.FIX_3D, for the barometer and GPS
 *
 * For a tick at which the IMU is due (vfc/sitl/simulation.py's Simulation._fused_step decides, and does the
 * rest of the tick in Python), it does in one call what Simulation._python_step's Python does up to the
 * tasks, and the attitude loop's compiled law:
 *
 *   1. The samples SensorSuite.sample would take, on the kernel's state (the quad's: Quadcopter reads its
 *      state from the kernel): Imu.sample (the body rates and specific force plus the IMU's biases and the
 *      next row of its noise, none when noise-free), Barometer.sample (baro not None: due and enabled;
 *      sim.sensors' isa_pressure, isa_temperature and isa_altitude), Gps.sample (gps not None; its
 *      Gauss-Markov error step and sim.geodesy's geodetic_from_enu) and Magnetometer.sample (mag not None;
 *      sim.rotation's rotation_matrix and euler_from_quat), each drawing its noise from its own stream as
 *      the Python does. Then the SensorReadings. classes = (SensorReadings, ImuSample, BaroSample, GpsSample,
 *      MagSample, NavEstimate), the types to make. The GPS goes first: for a GPS sample the Python must take
 *      (before the first fix, a used-up noise block, a number Python's math would raise on) the call returns
 *      None having changed nothing, and the caller runs the tick in Python.
 *   2. Estimator.update(readings, dt) through vfc._estimator's update (vfc/_estimator_api.h); when that
 *      declines the tick (None: a tick the Python estimator must take) the call stops here and returns
 *      (readings, None, None).
 *   3. With law an AttitudeLaw (the caller gives one only when the attitude loop is the tick's first task
 *      and FlightController.attitude_update is sure to take its compiled branch: compiled_attitude_law),
 *      the law on the new estimate's euler and rates and target's roll, pitch, yaw, yaw_rate and thrust
 *      (vfc/_fastpath_api.h): the rotor speeds as a tuple, or None when the allocation saturates (the
 *      Python allocator's tick). law None: None.
 *
 * Each step computes in the order of the Python it replaces (setup.py builds with -std=c99: no fused
 * multiply-add; pow, exp, log, sqrt, cbrt, atan2 are the libm functions Python's float ** and math module
 * call, with math.atan2's and float %'s conventions, and math.hypot is called as it is), so a flight with this tick is the Python flight bit for bit
 * (tests/unit/test_fused_tick.py). The sensors' attributes are read by name at every call (as their sample
 * methods read them), so a reconfigured sensor is sampled as the Python would.
 *
 * Builds against CPython 3.10-3.13.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <errno.h>
#include <string.h>

#include "_estimator_api.h"
#include "_fastpath_api.h"
#include "_kernel_api.h"
#include "_pymath.h"

static const SimKernelAPI *kernel_api;
static const VfcEstimatorAPI *estimator_api;
static const VfcFastpathAPI *fastpath_api;

enum { N_NOISE_FREE, N_GYRO_BIAS, N_ACCEL_BIAS, N_CONFIG, N_GYRO_NOISE_STD, N_ACCEL_NOISE_STD, N_NOISE, N_LEFT,
       N_BLOCK, N_NEXT, N_EULER, N_RATES, N_ROLL, N_PITCH, N_YAW, N_YAW_RATE, N_THRUST, N_HOME_ALT,
       N_PRESSURE_BIAS, N_PRESSURE_NOISE_STD, N_TEMPERATURE_NOISE_STD, N_EARTH_FIELD, N_NOISE_STD, N_BIAS_GAUSS,
       N_FIELD_ANGLE, N_ENABLED, N_LOCK_TIME, N_LAST_TIME, N_UNIT_ERROR, N_CORRELATION_TIME, N_HORIZONTAL_STD,
       N_VERTICAL_STD, N_VELOCITY_STD, N_VERTICAL_VELOCITY_STD, N_SATELLITES, N_LTP, N_LTP_C, N_LTP_O, N_COUNT };
static const char *const name_text[N_COUNT] = {
    "noise_free", "gyro_bias", "accel_bias", "config", "gyro_noise_std", "accel_noise_std", "_noise", "left",
    "block", "next", "euler", "rates", "roll", "pitch", "yaw", "yaw_rate", "thrust", "_home_alt",
    "pressure_bias", "pressure_noise_std", "temperature_noise_std", "earth_field_gauss", "noise_std", "bias_gauss",
    "_field_angle", "enabled", "lock_time", "_last_time", "_unit_error", "correlation_time", "horizontal_std",
    "vertical_std", "velocity_std", "vertical_velocity_std", "satellites", "_ltp", "_c", "_o",
};
static PyObject *name[N_COUNT];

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

/* The next row of k noise values of a sensor's sim.sensors._Normals into e, without taking it: the row
 * left - 1 of its flat block of doubles. Returns left (> 0), 0 when the block is used up (next() would draw
 * a new one), or -1 with an exception. */
static long noise_peek(PyObject *noise, Py_ssize_t k, double *e)
{
    PyObject *left_obj = PyObject_GetAttr(noise, name[N_LEFT]);
    if (left_obj == NULL) return -1;
    const long left = PyLong_AsLong(left_obj);
    Py_DECREF(left_obj);
    if (left == -1 && PyErr_Occurred()) return -1;
    if (left <= 0) return 0;
    PyObject *block = PyObject_GetAttr(noise, name[N_BLOCK]);
    if (block == NULL) return -1;
    Py_buffer view;
    const int got = PyObject_GetBuffer(block, &view, PyBUF_FORMAT);
    Py_DECREF(block);
    if (got < 0) return -1;
    const int doubles = view.itemsize == sizeof(double) && view.format != NULL && strcmp(view.format, "d") == 0;
    if (!doubles || view.len < (Py_ssize_t)(left * k * sizeof(double))) {
        PyBuffer_Release(&view);
        PyErr_Format(PyExc_ValueError, "a sensor's noise block must hold its `left` rows of %zd doubles", k);
        return -1;
    }
    memcpy(e, (const double *)view.buf + (left - 1) * k, k * sizeof(double));
    PyBuffer_Release(&view);
    return left;
}

/* Take the row noise_peek gave: left counted down to left - 1. */
static int noise_take(PyObject *noise, long left)
{
    PyObject *now = PyLong_FromLong(left - 1);
    if (now == NULL) return -1;
    const int rc = PyObject_SetAttr(noise, name[N_LEFT], now);
    Py_DECREF(now);
    return rc;
}

/* A sensor's next row of k noise values into e (sim.sensors._Normals.next: the row left - 1 of its block,
 * left counted down; a used-up block is drawn again by next() itself). */
static int noise_row(PyObject *sensor, Py_ssize_t k, double *e)
{
    PyObject *noise = PyObject_GetAttr(sensor, name[N_NOISE]);
    if (noise == NULL) return -1;
    int rc = -1;
    const long left = noise_peek(noise, k, e);
    if (left > 0) {
        rc = noise_take(noise, left);
    } else if (left == 0) {   /* a new block: next() draws it and hands out its first row */
        PyObject *row = PyObject_CallMethodNoArgs(noise, name[N_NEXT]);
        if (row != NULL) {
            rc = read_n(row, k, "noise row", e);
            Py_DECREF(row);
        }
    }
    Py_DECREF(noise);
    return rc;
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
        PyObject *config = NULL;
        int rc = attr_n(imu, N_GYRO_BIAS, 3, gb) < 0 || attr_n(imu, N_ACCEL_BIAS, 3, ab) < 0 || noise_row(imu, 6, e) < 0
                 || (config = PyObject_GetAttr(imu, name[N_CONFIG])) == NULL
                 || attr_double(config, N_GYRO_NOISE_STD, &sg) < 0 || attr_double(config, N_ACCEL_NOISE_STD, &sa) < 0;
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

/* sim.sensors' ISA constants (set by constants(); until then a barometer or GPS is a RuntimeError). */
static struct {
    int set;
    double p0, t0, lapse, tropopause, exponent, p11, h_strat;
} ISA;

/* True when a sensor is noise-free (its noise_free attribute), 0/1, or -1 with an exception. */
static int noise_free_of(PyObject *sensor)
{
    PyObject *nf = PyObject_GetAttr(sensor, name[N_NOISE_FREE]);
    if (nf == NULL) return -1;
    const int rc = PyObject_IsTrue(nf);
    Py_DECREF(nf);
    return rc;
}

/* Barometer.sample(quad, t) with isa_pressure, isa_temperature and isa_altitude, line by line, as a
 * BaroSample of cls; the errors Python's float arithmetic raises on the way (an overflowing power, a
 * pressure not above 0) are raised alike. */
static PyObject *baro_sample(PyObject *kernel, PyObject *baro, PyObject *t, PyObject *cls)
{
    double home_alt;
    if (attr_double(baro, N_HOME_ALT, &home_alt) < 0) return NULL;
    const double alt = home_alt + kernel_api->state(kernel)[2];
    double pressure;
    if (alt < ISA.tropopause) {   /* the base is above 0.75 here (or +inf): float ** takes libm's pow */
        const double base = 1.0 - ISA.lapse * alt / ISA.t0;
        const double power = pow(base, ISA.exponent);
        if (isinf(power) && isfinite(base)) {   /* float_pow's overflow */
            errno = ERANGE;
            return PyErr_SetFromErrno(PyExc_OverflowError);
        }
        pressure = ISA.p0 * power;
    } else {
        pressure = ISA.p11 * exp(-(alt - ISA.tropopause) / ISA.h_strat);
    }
    double temperature = ISA.t0 - ISA.lapse * (ISA.tropopause < alt ? ISA.tropopause : alt);   /* min(alt, 11 km) */
    const int noise_free = noise_free_of(baro);
    if (noise_free < 0) return NULL;
    if (!noise_free) {
        double bias, std_p, std_t, e[2];
        PyObject *config = PyObject_GetAttr(baro, name[N_CONFIG]);
        if (config == NULL) return NULL;
        const int rc = attr_double(config, N_PRESSURE_BIAS, &bias) < 0
                       || attr_double(config, N_PRESSURE_NOISE_STD, &std_p) < 0
                       || attr_double(config, N_TEMPERATURE_NOISE_STD, &std_t) < 0 || noise_row(baro, 2, e) < 0;
        Py_DECREF(config);
        if (rc) return NULL;
        pressure += bias + std_p * e[0];
        temperature += std_t * e[1];
    }
    double altitude;
    if (!(pressure > 0.0)) {
        PyObject *p = PyFloat_FromDouble(pressure);
        if (p != NULL) PyErr_Format(PyExc_ValueError, "pressure must be > 0 Pa, got %R", p);
        Py_XDECREF(p);
        return NULL;
    }
    if (pressure > ISA.p11) {
        const double ratio = pow(pressure / ISA.p0, 1.0 / ISA.exponent);
        altitude = ISA.t0 * (1.0 - ratio) / ISA.lapse;
    } else {
        altitude = ISA.tropopause - ISA.h_strat * log(pressure / ISA.p11);
    }
    PyObject *items[4] = {Py_NewRef(t), PyFloat_FromDouble(pressure), PyFloat_FromDouble(temperature),
                          PyFloat_FromDouble(altitude)};
    return make_record(cls, items, 4);
}

/* Magnetometer.sample(quad, t) with sim.rotation's rotation_matrix and euler_from_quat, line by line, as a
 * MagSample of cls. */
static PyObject *mag_sample(PyObject *kernel, PyObject *mag, PyObject *t, PyObject *cls)
{
    const double *s = kernel_api->state(kernel);
    const double w = s[6], x = s[7], y = s[8], z = s[9];
    const double R[3][3] = {
        {1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)},
        {2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)},
        {2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)},
    };
    double b[3], field_angle;
    PyObject *config = PyObject_GetAttr(mag, name[N_CONFIG]);
    if (config == NULL) return NULL;
    int rc = attr_n(config, N_EARTH_FIELD, 3, b) < 0 || attr_double(mag, N_FIELD_ANGLE, &field_angle) < 0;
    double m[3] = {R[0][0] * b[0] + R[1][0] * b[1] + R[2][0] * b[2], R[0][1] * b[0] + R[1][1] * b[1] + R[2][1] * b[2],
                   R[0][2] * b[0] + R[1][2] * b[1] + R[2][2] * b[2]};
    const int noise_free = rc ? 1 : noise_free_of(mag);
    if (!rc && noise_free < 0) rc = 1;
    if (!rc && !noise_free) {
        double std, h[3], e[3];
        rc = attr_double(config, N_NOISE_STD, &std) < 0 || attr_n(config, N_BIAS_GAUSS, 3, h) < 0
             || noise_row(mag, 3, e) < 0;
        for (int i = 0; i < 3 && !rc; i++) m[i] += h[i] + std * e[i];
    }
    Py_DECREF(config);
    if (rc) return NULL;
    const double wx = R[0][0] * m[0] + R[0][1] * m[1] + R[0][2] * m[2];
    const double wy = R[1][0] * m[0] + R[1][1] * m[1] + R[1][2] * m[2];
    const double yaw_q = pymath_atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));   /* euler_from_quat(q)[2] */
    const double yaw = yaw_q + field_angle - pymath_atan2(wy, wx);
    PyObject *items[3] = {Py_NewRef(t), float_tuple(m, 3), PyFloat_FromDouble(pymath_mod(0.5 * Py_MATH_PI - yaw,
                                                                                          2.0 * Py_MATH_PI))};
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

/* sim.geodesy's WGS-84 constants, math.hypot and sim.sensors.GpsFix.FIX_3D (set by constants()). */
static struct {
    double a, b, e2, ep2;
    PyObject *hypot, *fix_3d;
} GEO;

/* sim.geodesy._cbrt: math.cbrt from Python 3.11, before it copysign(abs(x) ** (1 / 3), x). */
static double py_cbrt(double x)
{
#if PY_VERSION_HEX >= 0x030B0000
    return cbrt(x);
#else
    return copysign(pow(fabs(x), 1.0 / 3.0), x);
#endif
}

/* math.sqrt where Python's raises nothing: -1 (the caller declines) for a negative argument. */
static int py_sqrt(double x, double *out)
{
    if (x < 0.0) return -1;
    *out = sqrt(x);
    return 0;
}

/* sim.geodesy.ecef_to_geodetic, line by line, into llh (degrees, degrees, metres); -1 where the Python's
 * math.sqrt or a division would raise, or a number is not finite (the caller declines). */
static int ecef_to_geodetic(double x, double y, double z, double *llh)
{
    const double a2 = GEO.a * GEO.a, b2 = GEO.b * GEO.b, e2 = GEO.e2;
    const double p2 = x * x + y * y;
    double p, root, s_arg, q, r0_root, u, v;
    if (py_sqrt(p2, &p) < 0) return -1;
    const double z2 = z * z;
    const double f = 54.0 * b2 * z2;
    const double g = p2 + (1.0 - e2) * z2 - e2 * (a2 - b2);
    if (g * g * g == 0.0) return -1;
    const double c = e2 * e2 * f * p2 / (g * g * g);
    if (py_sqrt(c * c + 2.0 * c, &root) < 0) return -1;
    s_arg = py_cbrt(1.0 + c + root);
    if (s_arg == 0.0) return -1;
    const double k = s_arg + 1.0 + 1.0 / s_arg;
    if (k == 0.0) return -1;
    const double den = 3.0 * k * k * g * g;
    if (den == 0.0) return -1;
    const double pp = f / den;
    if (py_sqrt(1.0 + 2.0 * e2 * e2 * pp, &q) < 0 || q == 0.0 || 1.0 + q == 0.0 || q * (1.0 + q) == 0.0) return -1;
    const double r0_sq = 0.5 * a2 * (1.0 + 1.0 / q) - pp * (1.0 - e2) * z2 / (q * (1.0 + q)) - 0.5 * pp * p2;
    if (py_sqrt(0.0 > r0_sq ? 0.0 : r0_sq, &r0_root) < 0) return -1;   /* max(r0_sq, 0.0) */
    const double r0 = -pp * e2 * p / (1.0 + q) + r0_root;
    const double t = p - e2 * r0;
    if (py_sqrt(t * t + z2, &u) < 0 || py_sqrt(t * t + (1.0 - e2) * z2, &v) < 0 || GEO.a * v == 0.0) return -1;
    const double z0 = b2 * z / (GEO.a * v);
    const double alt = u * (1.0 - b2 / (GEO.a * v));
    const double lat = pymath_atan2(z + GEO.ep2 * z0, p);
    const double lon = pymath_atan2(y, x);
    const double rad_to_deg = 180.0 / Py_MATH_PI;   /* math.degrees */
    llh[0] = rad_to_deg * lat;
    llh[1] = rad_to_deg * lon;
    llh[2] = alt;
    return isfinite(llh[0]) && isfinite(llh[1]) && isfinite(llh[2]) ? 0 : -1;
}

/* Gps.sample(quad, t) with its Gauss-Markov step, position_error and LocalTangentPlane.geodetic_from_enu,
 * line by line, as a GpsSample of cls. *declined = 1 (NULL returned, nothing changed) for a tick the Python
 * must sample: before the first fix (lock_time), a used-up noise block, or a number the Python's math would
 * raise on or a non-finite one. The GPS must be enabled (the caller checks). */
static PyObject *gps_sample(PyObject *kernel, PyObject *gps, double t, PyObject *t_obj, PyObject *cls, int *declined)
{
    PyObject *config = NULL, *noise = NULL, *last_obj = NULL, *unit = NULL, *ltp = NULL, *result = NULL;
    PyObject *hs_obj = NULL, *vs_obj = NULL, *sats = NULL, *cobj = NULL, *oobj = NULL;
    *declined = 1;
    double lock_time, tau, hs, vs, vel_std, vvel_std, e[6], u[3], lc[4], lo[3];
    long left = 0;
    int have_last = 0, noise_free;
    double last = 0.0;
    if ((config = PyObject_GetAttr(gps, name[N_CONFIG])) == NULL || attr_double(config, N_LOCK_TIME, &lock_time) < 0) {
        *declined = 0;
        goto done;
    }
    if (t < lock_time) goto done;   /* _no_fix */
    const double *s = kernel_api->state(kernel);
    double x = s[0], y = s[1], z = s[2], ve = s[3], vn = s[4], vu = s[5];
    *declined = 0;
    if ((noise_free = noise_free_of(gps)) < 0) goto done;
    if ((hs_obj = PyObject_GetAttr(config, name[N_HORIZONTAL_STD])) == NULL
        || (vs_obj = PyObject_GetAttr(config, name[N_VERTICAL_STD])) == NULL
        || (sats = PyObject_GetAttr(config, name[N_SATELLITES])) == NULL
        || to_double(hs_obj, "horizontal_std", &hs) < 0 || to_double(vs_obj, "vertical_std", &vs) < 0
        || (ltp = PyObject_GetAttr(gps, name[N_LTP])) == NULL || (cobj = PyObject_GetAttr(ltp, name[N_LTP_C])) == NULL
        || (oobj = PyObject_GetAttr(ltp, name[N_LTP_O])) == NULL || read_n(cobj, 4, "_ltp._c", lc) < 0
        || read_n(oobj, 3, "_ltp._o", lo) < 0) {
        goto done;
    }
    int stepped = 0;
    if (!noise_free) {
        if ((noise = PyObject_GetAttr(gps, name[N_NOISE])) == NULL || (left = noise_peek(noise, 6, e)) < 0) goto done;
        if (left == 0) {   /* next() draws a new block: the Python's tick */
            *declined = 1;
            goto done;
        }
        if ((last_obj = PyObject_GetAttr(gps, name[N_LAST_TIME])) == NULL
            || (unit = PyObject_GetAttr(gps, name[N_UNIT_ERROR])) == NULL || read_n(unit, 3, "_unit_error", u) < 0
            || attr_double(config, N_CORRELATION_TIME, &tau) < 0 || attr_double(config, N_VELOCITY_STD, &vel_std) < 0
            || attr_double(config, N_VERTICAL_VELOCITY_STD, &vvel_std) < 0) {
            goto done;
        }
        if (!PyList_CheckExact(unit) || PyList_GET_SIZE(unit) != 3) {   /* not the Python's list: Python */
            *declined = 1;
            goto done;
        }
        have_last = last_obj != Py_None;
        if (have_last && to_double(last_obj, "_last_time", &last) < 0) goto done;
        if (have_last && t > last) {   /* the exact discretisation of the first-order process */
            if (tau == 0.0) {
                *declined = 1;
                goto done;
            }
            const double a = exp(-(t - last) / tau);
            double b;
            if (py_sqrt(1.0 - a * a, &b) < 0) {
                *declined = 1;
                goto done;
            }
            for (int i = 0; i < 3; i++) u[i] = a * u[i] + b * e[i];
            stepped = 1;
        }
        x = x + hs * u[0];   /* position_error: (hs u0, hs u1, vs u2) */
        y = y + hs * u[1];
        z = z + vs * u[2];
        ve += vel_std * e[3];
        vn += vel_std * e[4];
        vu += vvel_std * e[5];
    }
    /* geodetic_from_enu: ecef_from_enu, then ecef_to_geodetic */
    const double slat = lc[0], clat = lc[1], slon = lc[2], clon = lc[3];
    const double tt = -slat * y + clat * z;
    double llh[3];
    if (ecef_to_geodetic(lo[0] - slon * x + clon * tt, lo[1] + clon * x + slon * tt, lo[2] + clat * y + slat * z,
                         llh) < 0
        || !isfinite(ve) || !isfinite(vn) || !isfinite(vu)) {
        *declined = 1;
        goto done;
    }
    const double course = pymath_mod(pymath_atan2(ve, vn), 2.0 * Py_MATH_PI);
    PyObject *hv[2] = {PyFloat_FromDouble(ve), PyFloat_FromDouble(vn)};
    PyObject *speed = hv[0] != NULL && hv[1] != NULL ? PyObject_Vectorcall(GEO.hypot, hv, 2, NULL) : NULL;
    Py_XDECREF(hv[0]);
    Py_XDECREF(hv[1]);
    if (speed == NULL) goto done;
    /* commit what the Python changes: the noise row taken, the error process, the last fix time */
    if (!noise_free) {
        if (noise_take(noise, left) < 0) {
            Py_DECREF(speed);
            goto done;
        }
        for (int i = 0; i < 3 && stepped; i++) {
            PyObject *f = PyFloat_FromDouble(u[i]);
            if (f == NULL || PyList_SetItem(unit, i, f) < 0) {
                Py_DECREF(speed);
                goto done;
            }
        }
        if (PyObject_SetAttr(gps, name[N_LAST_TIME], t_obj) < 0) {
            Py_DECREF(speed);
            goto done;
        }
    }
    const double floor_std = 0.01;   /* max(std, 0.01): the std's own object unless 0.01 is larger */
    PyObject *items[11] = {
        Py_NewRef(t_obj), Py_NewRef(GEO.fix_3d), PyFloat_FromDouble(llh[0]), PyFloat_FromDouble(llh[1]),
        PyFloat_FromDouble(llh[2]), Py_BuildValue("(ddd)", ve, vn, vu), speed, PyFloat_FromDouble(course),
        Py_NewRef(sats), floor_std > hs ? PyFloat_FromDouble(floor_std) : Py_NewRef(hs_obj),
        floor_std > vs ? PyFloat_FromDouble(floor_std) : Py_NewRef(vs_obj)};
    result = make_record(cls, items, 11);
done:
    Py_XDECREF(config);
    Py_XDECREF(noise);
    Py_XDECREF(last_obj);
    Py_XDECREF(unit);
    Py_XDECREF(ltp);
    Py_XDECREF(hs_obj);
    Py_XDECREF(vs_obj);
    Py_XDECREF(sats);
    Py_XDECREF(cobj);
    Py_XDECREF(oobj);
    return result;
}

enum { C_READINGS, C_IMU, C_BARO, C_GPS, C_MAG, C_ESTIMATE, C_COUNT };

static PyObject *py_imu_tick(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 12) {
        PyErr_Format(PyExc_TypeError, "imu_tick() takes 12 arguments (kernel, imu, baro, gps_sample, mag, tick, t, "
                     "est, dt, law, target, classes), %zd given", nargs);
        return NULL;
    }
    PyObject *kernel = args[0], *imu = args[1], *baro = args[2], *gps = args[3], *mag = args[4], *tick = args[5],
             *t = args[6], *est = args[7], *law = args[9], *target = args[10], *classes = args[11];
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
    if (!PyTuple_Check(classes) || PyTuple_GET_SIZE(classes) != C_COUNT) {
        PyErr_SetString(PyExc_TypeError, "classes must be a tuple (SensorReadings, ImuSample, BaroSample, "
                        "GpsSample, MagSample, NavEstimate)");
        return NULL;
    }
    if ((baro != Py_None || gps != Py_None) && !ISA.set) {
        PyErr_SetString(PyExc_RuntimeError, "imu_tick() with a barometer or a GPS needs constants() first");
        return NULL;
    }
    double t_value;
    if (to_double(args[8], "dt", &dt) < 0 || to_double(t, "t", &t_value) < 0) return NULL;
    PyObject *sample = NULL, *baro_s = Py_NewRef(Py_None), *gps_s = Py_NewRef(Py_None), *mag_s = Py_NewRef(Py_None),
             *readings = NULL, *estimate = NULL, *commands = NULL, *result = NULL;
    if (gps != Py_None) {   /* first: a GPS sample it declines leaves everything as it was */
        int declined;
        Py_SETREF(gps_s, gps_sample(kernel, gps, t_value, t, PyTuple_GET_ITEM(classes, C_GPS), &declined));
        if (gps_s == NULL) {
            if (declined) result = Py_NewRef(Py_None);
            goto done;
        }
    }
    /* the other samples; each sensor draws from its own stream, so the order does not matter */
    if ((sample = imu_sample(kernel, imu, t, PyTuple_GET_ITEM(classes, C_IMU))) == NULL) goto done;
    if (baro != Py_None) {
        Py_SETREF(baro_s, baro_sample(kernel, baro, t, PyTuple_GET_ITEM(classes, C_BARO)));
        if (baro_s == NULL) goto done;
    }
    if (mag != Py_None) {
        Py_SETREF(mag_s, mag_sample(kernel, mag, t, PyTuple_GET_ITEM(classes, C_MAG)));
        if (mag_s == NULL) goto done;
    }
    PyObject *readings_items[6] = {Py_NewRef(tick), Py_NewRef(t), Py_NewRef(sample), Py_NewRef(baro_s),
                                   Py_NewRef(gps_s), Py_NewRef(mag_s)};
    if ((readings = make_record(PyTuple_GET_ITEM(classes, C_READINGS), readings_items, 6)) == NULL) goto done;
    estimate = estimator_api->update(est, PyTuple_GET_ITEM(sample, 1), PyTuple_GET_ITEM(sample, 2), baro_s,
                                     gps_s, mag_s, dt, PyTuple_GET_ITEM(classes, C_ESTIMATE));
    if (estimate == NULL) goto done;
    if (estimate == Py_None || law == Py_None) {
        commands = Py_NewRef(Py_None);
    } else if ((commands = law_commands(law, estimate, target)) == NULL) {
        goto done;
    }
    result = PyTuple_Pack(3, readings, estimate, commands);
done:
    Py_XDECREF(sample);
    Py_XDECREF(baro_s);
    Py_XDECREF(gps_s);
    Py_XDECREF(mag_s);
    Py_XDECREF(readings);
    Py_XDECREF(estimate);
    Py_XDECREF(commands);
    return result;
}

static PyObject *py_constants(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    double v[11];
    if (nargs != 12) {
        PyErr_Format(PyExc_TypeError, "constants() takes 12 arguments (p0, t0, lapse, tropopause, exponent, p11, "
                     "h_strat, wgs84_a, wgs84_b, wgs84_e2, wgs84_ep2, fix_3d), %zd given", nargs);
        return NULL;
    }
    for (int i = 0; i < 11; i++) {
        if (to_double(args[i], "constant", &v[i]) < 0) return NULL;
    }
    if (GEO.hypot == NULL) {
        PyObject *math = PyImport_ImportModule("math");
        if (math == NULL) return NULL;
        GEO.hypot = PyObject_GetAttrString(math, "hypot");
        Py_DECREF(math);
        if (GEO.hypot == NULL) return NULL;
    }
    ISA.p0 = v[0];
    ISA.t0 = v[1];
    ISA.lapse = v[2];
    ISA.tropopause = v[3];
    ISA.exponent = v[4];
    ISA.p11 = v[5];
    ISA.h_strat = v[6];
    GEO.a = v[7];
    GEO.b = v[8];
    GEO.e2 = v[9];
    GEO.ep2 = v[10];
    Py_XSETREF(GEO.fix_3d, Py_NewRef(args[11]));
    ISA.set = 1;
    Py_RETURN_NONE;
}

static PyMethodDef module_methods[] = {
    {"imu_tick", (PyCFunction)(void (*)(void))py_imu_tick, METH_FASTCALL,
     "imu_tick(kernel, imu, baro, gps, mag, tick, t, est, dt, law, target, classes)\n"
     "-> (readings, estimate or None, rotor commands or None), or None\n\n"
     "A controller tick's sensor samples (the IMU, and the barometer, GPS and magnetometer unless None),\n"
     "estimator update and compiled attitude law in one call (see the module source's header and\n"
     "vfc.sitl.simulation). None: a GPS sample it leaves to the Python, nothing done."},
    {"constants", (PyCFunction)(void (*)(void))py_constants, METH_FASTCALL,
     "constants(p0, t0, lapse, tropopause, exponent, p11, h_strat, wgs84_a, wgs84_b, wgs84_e2, wgs84_ep2,\n"
     "fix_3d) -> None\n\n"
     "sim.sensors' ISA and sim.geodesy's WGS-84 constants and GpsFix.FIX_3D, for the barometer and GPS\n"
     "samples (until given, imu_tick refuses those)."},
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
