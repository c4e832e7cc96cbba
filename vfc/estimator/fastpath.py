"""The estimator's compiled fast path: the per-IMU-sample arithmetic of the filters in one C call.

``vfc._estimator`` (built by setup.py when a C compiler is present) runs ``AttitudeFilter.update`` and the
``AxisKalman.predict`` of the three axes (``imu_step``), an axis's ``propagate`` and measurement
``update``s (``fuse``), the published estimate's vectors (``estimate_vectors``) and
``sim.rotation.euler_from_quat``, in the same operation order as the Python code, on the Python objects' own
state: the estimate is the Python reference's bit for bit (tests/unit/test_estimator_fastpath.py compares
with ==). ``Estimator`` uses it when it is built and ``Estimator.use_fastpath`` is true; without it the
Python filters run alone.
"""

from __future__ import annotations

from types import ModuleType

_c: ModuleType | None
try:  # the compiled fast path is optional (built by setup.py when a C compiler is present)
    from vfc import _estimator as _c
except ImportError:  # pragma: no cover - exercised on machines without a compiler
    _c = None

compiled: ModuleType | None = _c
"""The ``vfc._estimator`` module, or None when it is not built."""


def available() -> bool:
    """True when the compiled estimator path ``vfc._estimator`` was built and imports."""
    return compiled is not None
