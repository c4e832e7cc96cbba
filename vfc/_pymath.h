/* Python's float arithmetic where C's differs, for the extensions that must give the Python's numbers bit for
 * bit (vfc/_estimator.c, vfc/_fastpath.c, vfc/sitl/_tick.c).
 *
 *   pymath_mod(a, b)      a % b on floats (CPython's float_rem): the remainder takes the sign of b; b != 0
 *   pymath_wrap_pi(x)     sim.rotation.wrap_pi: (x + pi) % (2 pi) - pi
 *   pymath_atan2(y, x)    math.atan2 (CPython's m_atan2): C99's atan2 but for its NaN, infinity and zero
 *                         conventions
 *
 * and the conversions they share: to_double (a real number as Python arithmetic takes it, or a TypeError
 * naming it) and float_tuple (a tuple of C doubles).
 */
#ifndef VFC_PYMATH_H
#define VFC_PYMATH_H

#include <Python.h>
#include <math.h>

static inline double pymath_mod(double a, double b)
{
    double mod = fmod(a, b);
    if (mod) {
        if ((b < 0) != (mod < 0)) mod += b;
    } else {
        mod = copysign(0.0, b);
    }
    return mod;
}

static inline double pymath_wrap_pi(double angle)
{
    return pymath_mod(angle + Py_MATH_PI, 2.0 * Py_MATH_PI) - Py_MATH_PI;
}

static inline double pymath_atan2(double y, double x)
{
    if (isnan(x) || isnan(y)) return Py_NAN;
    if (isinf(y)) {
        if (isinf(x)) {
            if (copysign(1., x) == 1.) return copysign(0.25 * Py_MATH_PI, y);
            return copysign(0.75 * Py_MATH_PI, y);
        }
        return copysign(0.5 * Py_MATH_PI, y);
    }
    if (isinf(x) || y == 0.) {
        if (copysign(1., x) == 1.) return copysign(0., y);
        return copysign(Py_MATH_PI, y);
    }
    return atan2(y, x);
}

/* A real number as Python arithmetic would see it (int or float); a TypeError names it ``what``. */
static inline int to_double(PyObject *o, const char *what, double *out)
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

/* A tuple of n floats. */
static inline PyObject *float_tuple(const double *v, Py_ssize_t n)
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

#endif
