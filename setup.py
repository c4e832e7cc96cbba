"""Build hook for the optional compiled extensions: the physics kernel (``sim._kernel``), the attitude
loop's fast path (``vfc._fastpath``), the estimator's (``vfc._estimator``) and the harness's IMU-only tick
(``vfc.sitl._tick``, which calls the other three through their C APIs: ``*_api.h`` beside each).

Everything else is declared in ``pyproject.toml``. All C extensions are optional: without a C compiler
the install still succeeds, ``sim`` falls back to its plain-Python integrator and ``vfc`` to its Python
attitude laws and estimator filters (slower, same results).
"""

from setuptools import Extension, setup

# -std=c99: GCC then does not contract a * b + c into a fused multiply-add, so C rounds as the Python does.
CFLAGS = ["-O3", "-std=c99"]

setup(
    ext_modules=[
        Extension("sim._kernel", sources=["sim/_kernel.c"], depends=["sim/_kernel_api.h"],
                  extra_compile_args=CFLAGS, optional=True),
        Extension("vfc._fastpath", sources=["vfc/_fastpath.c"], depends=["vfc/_fastpath_api.h", "vfc/_pymath.h"],
                  extra_compile_args=CFLAGS, optional=True),
        Extension("vfc._estimator", sources=["vfc/_estimator.c"], depends=["vfc/_estimator_api.h", "vfc/_pymath.h"],
                  extra_compile_args=CFLAGS, optional=True),
        Extension("vfc.sitl._tick", sources=["vfc/sitl/_tick.c"], include_dirs=["sim", "vfc"],
                  depends=["sim/_kernel_api.h", "vfc/_fastpath_api.h", "vfc/_estimator_api.h", "vfc/_pymath.h"],
                  extra_compile_args=CFLAGS, optional=True),
    ]
)
