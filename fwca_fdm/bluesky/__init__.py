"""fwca in BlueSky: the law as a conflict-resolution plugin, scenario files, a cross-simulator check.

* :mod:`frames`: BlueSky's lat/lon/knots/feet <-> the law's north/east metres (pure numpy).
* :mod:`scn`: scenarios as BlueSky ``.scn`` files and the plugin file (no BlueSky import).
* :mod:`plugin`: the ``RESO FWCA`` method (imports BlueSky; loaded by BlueSky itself).
* :mod:`flight`: fly ``.scn`` files headless in a child BlueSky and record the traffic.
* :mod:`check`: the same encounters in BlueSky and in fwca's kinematic model, judged alike.

Imports point down: this package uses ``law/``, ``scenario/``, ``sim/`` (two public
functions), ``campaign/`` (encounter generation and the batch entry point); nothing
below imports it. See ``docs/bluesky.md``.
"""
