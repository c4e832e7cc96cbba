"""``vfc sweep``: one mission flown many times over axes (seeds, wind, parameters, airframes, faults) on Dask
distributed, one row per run (composition root: it runs ``vfc.app``'s headless flight in workers).

Notebook use::

    from vfc.sweep import Axes, run
    from vfc.sweep.axes import parse_wind
    table = run("mission.plan", Axes(winds=[parse_wind("0:12:3,0:360:45")]))   # a pyarrow.Table

Needs the ``sweep`` extra (``pip install vfc[sweep]``: dask[distributed], pyarrow, tqdm).
"""

from vfc.sweep.axes import Axes, AxisError, Run
from vfc.sweep.engine import run

__all__ = ["Axes", "AxisError", "Run", "run"]
