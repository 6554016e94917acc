"""fcsmpc-cosim: FCS-MPC plants and controllers as FMUs, and the co-simulation master.

The Python API (:mod:`cosim.api`)::

    import cosim
    r = cosim.simulate("vsi-rl-fcs", stop_time=0.15)
    r.metrics["thd_h50_pct"], r.units["plant.ia"], r.data, r.run_dir, r.plot()
"""
from importlib import metadata as _metadata

from cosim.api import (Result, build, compare, export_osp, export_ssp, load, plot, reproduce, run, show, simulate,
                       sweep, validate)

try:
    __version__ = _metadata.version("fcsmpc-cosim")
except _metadata.PackageNotFoundError:   # a source tree that is not installed
    __version__ = "0+unknown"

__all__ = ["Result", "build", "compare", "export_osp", "export_ssp", "load", "plot", "reproduce", "run", "show",
           "simulate", "sweep", "validate", "__version__"]
