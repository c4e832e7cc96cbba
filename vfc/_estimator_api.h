/* The C API of vfc._estimator for other extensions: a PyCapsule named "vfc._estimator._C_API" holding a
 * VfcEstimatorAPI (import it with PyCapsule_Import(VFC_ESTIMATOR_API_NAME, 0) and check .version).
 *
 * update() is vfc._estimator.update(est, readings, dt, estimate_class) with the samples given one by one
 * instead of in a SensorReadings: gyro and accel are the IMU sample's (NULL: no IMU sample), baro, gps and
 * mag the samples or Py_None (all borrowed). It returns the new estimate (a new reference; est.estimate is
 * set to it), Py_None (a new reference) having changed nothing for a tick Estimator.update must take in
 * Python, or NULL with an exception.
 */
#ifndef VFC_ESTIMATOR_API_H
#define VFC_ESTIMATOR_API_H

#include <Python.h>

#define VFC_ESTIMATOR_API_NAME "vfc._estimator._C_API"
#define VFC_ESTIMATOR_API_VERSION 1

typedef struct {
    int version;   /* VFC_ESTIMATOR_API_VERSION */
    PyObject *(*update)(PyObject *est, PyObject *gyro, PyObject *accel, PyObject *baro, PyObject *gps,
                        PyObject *mag, double dt, PyObject *estimate_class);
} VfcEstimatorAPI;

#endif
