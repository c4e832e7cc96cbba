"""The composition root: the only package that wires ``sim``, ``vfc``, ``mavlink_bridge`` and ``logs``
together. ``cli`` (the ``vfc`` command), ``options`` (a run's options and the Simulation they build),
``run`` (``vfc run``), ``fly`` (``vfc fly``), ``pacing``, ``recording`` (the run's log) and ``resim``
(``vfc replay``/``--resim``)."""
