"""MDS shared package: message models, bus layer, geodesy, configuration and the ``mds`` CLI."""

import os as _os

# MDS speaks MAVLink 2 only. pymavlink picks its wire version from this variable when mavutil is first
# imported (and mavwp reads it again at run time), so it is set once here, before any MDS module can
# import pymavlink, for every process and test alike.
_os.environ.setdefault("MAVLINK20", "1")

__all__ = ["__version__"]

__version__ = "0.1.0"
