/* The C API of sim._kernel for other extensions: a PyCapsule named "sim._kernel._C_API" holding a
 * SimKernelAPI (import it with PyCapsule_Import(SIM_KERNEL_API_NAME, 0) and check .version).
 *
 * The functions work on a sim._kernel.Kernel (or a subclass: check with PyObject_TypeCheck(obj, api->type))
 * and do exactly what its methods do, without the Python argument handling: step() is Kernel.step's
 * n RK4 substeps with the commands held; state() and aux() are its 17-element state and 7 auxiliary
 * outputs (sim/dynamics.py's STATE_SIZE and AUX_* layout), valid while the kernel lives.
 */
#ifndef SIM_KERNEL_API_H
#define SIM_KERNEL_API_H

#include <Python.h>

#define SIM_KERNEL_API_NAME "sim._kernel._C_API"
#define SIM_KERNEL_API_VERSION 1

typedef struct {
    int version;                                                     /* SIM_KERNEL_API_VERSION */
    PyTypeObject *type;                                              /* sim._kernel.Kernel */
    void (*step)(PyObject *kernel, const double *cmd, long n, double h);   /* Kernel.step(*cmd, n, h) */
    const double *(*state)(PyObject *kernel);                        /* Kernel.get_state() as doubles */
    const double *(*aux)(PyObject *kernel);                          /* Kernel.get_aux() as doubles */
} SimKernelAPI;

#endif
