"""Is a vehicle ready to arm? What a ground station waits for before it arms (pure, no I/O).

A ground station arms a vehicle for a mission only once it reported a home position (``HOME_POSITION``:
the estimator has a global position, so the mission's coordinates mean something) and a 3D GPS fix
(``GPS_RAW_INT.fix_type``): those are worth waiting for, they come by themselves after boot. Failing
pre-arm checks (``SYS_STATUS``, sensor bit ``MAV_SYS_STATUS_PREARM_CHECK``) make a vehicle not ready
too, but waiting rarely fixes them (low battery, an invalid mission): the arming attempt then lets the
autopilot say why itself (``NotReady.wait`` is False). Each check is a named predicate with a stable code.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["GPS_FIX_NAMES", "MAV_SYS_STATUS_PREARM_CHECK", "NotReady", "VehicleReadiness", "not_ready"]

MAV_SYS_STATUS_PREARM_CHECK = 0x1000_0000
GPS_FIX_NAMES = {0: "no GPS", 1: "no fix", 2: "2D fix", 3: "3D fix", 4: "DGPS", 5: "RTK float",
                 6: "RTK fixed", 7: "static", 8: "PPP"}
_MIN_FIX = 3


@dataclass(frozen=True, slots=True)
class VehicleReadiness:
    """What the vehicle said so far: ``None`` where it said nothing yet."""

    home_position: bool
    gps_fix_type: int | None
    satellites: int | None
    prearm_ok: bool | None  # None: the autopilot does not report its pre-arm checks


@dataclass(frozen=True, slots=True)
class NotReady:
    """One failing readiness check: a stable ``code`` and what to tell the pilot."""

    code: str
    text: str
    wait: bool = True
    """Worth waiting for before arming (it resolves by itself); False: arm and let the vehicle say why."""


def _home(r: VehicleReadiness) -> NotReady | None:
    if r.home_position:
        return None
    return NotReady("no_home_position", "no home position yet (HOME_POSITION not received)")


def _gps(r: VehicleReadiness) -> NotReady | None:
    if r.gps_fix_type is None:
        return NotReady("no_gps_report", "no GPS report yet (GPS_RAW_INT not received)")
    if r.gps_fix_type >= _MIN_FIX:
        return None
    name = GPS_FIX_NAMES.get(r.gps_fix_type, f"fix type {r.gps_fix_type}")
    sats = "" if r.satellites is None else f", {r.satellites} satellites"
    return NotReady("gps_fix_too_low", f"GPS {name}{sats} (a 3D fix is needed)")


def _prearm(r: VehicleReadiness) -> NotReady | None:
    if r.prearm_ok is not False:
        return None
    return NotReady("prearm_checks_failing", "the autopilot's pre-arm checks fail (SYS_STATUS)", wait=False)


_CHECKS = (_home, _gps, _prearm)


def not_ready(readiness: VehicleReadiness) -> list[NotReady]:
    """The failing checks, in the order a pilot would fix them; empty when the vehicle may arm."""
    return [problem for check in _CHECKS if (problem := check(readiness)) is not None]
