"""The MDS services, one package each; importing any of them sets up :mod:`shared` first."""

import shared as _shared  # noqa: F401  (MAVLink 2 for pymavlink, before any service imports it)
