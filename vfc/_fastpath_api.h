/* The C API of vfc._fastpath for other extensions: a PyCapsule named "vfc._fastpath._C_API" holding a
 * VfcFastpathAPI (import it with PyCapsule_Import(VFC_FASTPATH_API_NAME, 0) and check .version).
 *
 * eval() is AttitudeLaw.rotor_speeds on doubles: euler (roll, pitch, yaw) [rad], nu = body rates (p, q, r)
 * [rad/s], target = (roll, pitch, yaw, yaw_rate, thrust); it writes the four rotor speeds and returns 1, or
 * returns 0 (rotor_speeds' None) when the allocation would saturate. law must be an AttitudeLaw
 * (Py_IS_TYPE(law, api->type)).
 */
#ifndef VFC_FASTPATH_API_H
#define VFC_FASTPATH_API_H

#include <Python.h>

#define VFC_FASTPATH_API_NAME "vfc._fastpath._C_API"
#define VFC_FASTPATH_API_VERSION 1

typedef struct {
    int version;                /* VFC_FASTPATH_API_VERSION */
    PyTypeObject *type;         /* vfc._fastpath.AttitudeLaw */
    int (*eval)(PyObject *law, const double *euler, const double *nu, const double *target, double *speeds);
} VfcFastpathAPI;

#endif
