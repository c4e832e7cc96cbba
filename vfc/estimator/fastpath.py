"""The estimator's compiled fast path: the per-tick arithmetic of the filters in C.

``vfc._estimator`` (built by setup.py when a C compiler is present) runs ``Estimator.update`` whole
(``update``: one C call per tick) for the ticks that need no Python code: once the at-rest alignment is
over, every tick with an IMU sample but a few rare ones (the one that ends the alignment, the first
barometer sample after an outage, the first fix after a GPS gap, a magnetometer sample before the heading
is set); during the alignment, the IMU-only ticks. It returns None, having changed nothing, for the others,
which ``Estimator.update`` runs in Python with the smaller C pieces: ``AttitudeFilter.update`` and the
``AxisKalman.predict`` of the three axes (``imu_step``), an axis's ``propagate`` and measurement
``update``s (``fuse``), the published estimate's vectors (``estimate_vectors``) and
``sim.rotation.euler_from_quat``. All of them compute in the same operation order as the Python code, on
the Python objects' own state: the estimate is the Python reference's bit for bit
(tests/unit/test_estimator_fastpath.py compares with ==). With the extension built, ``AttitudeFilter`` and
``AxisKalman`` keep their numbers in its ``AttitudeState`` and ``AxisState`` bases, as C doubles (read and
written from Python as float attributes), so the C code reads and writes them without a float object.
``Estimator`` uses it when it is built and ``Estimator.use_fastpath`` is true; without it the Python
filters run alone.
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
