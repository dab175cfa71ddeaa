"""A MAVLink camera's capture state: image capture by interval, count or distance, video; and how missions
address cameras.

Used by the simulated vehicle's camera component and by the onboard controller acting as the MAVLink camera
of a real autopilot (:mod:`services.measurement.mavlink_camera`). Pure: it turns camera commands
(:func:`capture_command`) into :class:`Capture` records at the vehicle's position; the MAVLink side
sends them as geotagged ``CAMERA_IMAGE_CAPTURED``. Like a real camera's storage, it keeps every capture
it took, so a ground station that missed a ``CAMERA_IMAGE_CAPTURED`` can ask for it again
(``MAV_CMD_REQUEST_MESSAGE`` with param1 263, param2 the first index, param3 the range:
:func:`requested_indices`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from shared.mavlink.commands import MavCmd

__all__ = ["CAMERA_COMPONENTS", "MAV_COMP_ID_CAMERA", "VIDEO_COMMANDS", "Camera", "CameraPose", "Capture",
           "camera_component", "camera_number", "capture_command", "requested_indices",
           "still_camera_components"]

MAV_COMP_ID_CAMERA = 100
CAMERA_COMPONENTS = tuple(range(MAV_COMP_ID_CAMERA, MAV_COMP_ID_CAMERA + 6))
"""MAV_COMP_ID_CAMERA .. MAV_COMP_ID_CAMERA6: the component ids MAVLink reserves for cameras."""


class SensorLike(Protocol):
    """What :func:`still_camera_components` reads of a mission's sensor (read-only, so a frozen model with
    a ``Literal`` kind fits)."""

    @property
    def id(self) -> str: ...

    @property
    def kind(self) -> str: ...


IMAGE_START_CAPTURE, IMAGE_STOP_CAPTURE = MavCmd.IMAGE_START_CAPTURE, MavCmd.IMAGE_STOP_CAPTURE
DO_DIGICAM_CONTROL = MavCmd.DO_DIGICAM_CONTROL
VIDEO_START_CAPTURE, VIDEO_STOP_CAPTURE = MavCmd.VIDEO_START_CAPTURE, MavCmd.VIDEO_STOP_CAPTURE
VIDEO_COMMANDS = frozenset({VIDEO_START_CAPTURE, VIDEO_STOP_CAPTURE})
"""Commands a camera answers with its CAMERA_CAPTURE_STATUS after the ack."""


def camera_component(number: int) -> int:
    """The component id of still camera ``number`` (1-6), as a mission's camera items address it.

    MAVLink's IMAGE_START_CAPTURE param 1 is 0 for all cameras, 1-6 for a camera attached to the autopilot
    and 7-255 for a camera component's id; PX4 v1.16 takes any 1-255 as a component id (navigator's
    ``publish_vehicle_command``), so only the component id reaches a MAVLink camera on both readings.
    """
    if not 1 <= number <= len(CAMERA_COMPONENTS):
        raise ValueError(f"camera number {number}: MAVLink has component ids for cameras 1 to 6")
    return MAV_COMP_ID_CAMERA + number - 1


def still_camera_components(sensors: Sequence[SensorLike]) -> dict[str, int]:
    """Sensor id -> the component id a mission's camera items address it by: the vehicle's still cameras
    (every sensor but video ones) in the order the mission lists them, 100 up; past six, none."""
    stills = [s for s in sensors if s.kind != "video"]
    return {s.id: camera_component(n + 1) for n, s in enumerate(stills[:len(CAMERA_COMPONENTS)])}


def camera_number(param1: float) -> int:
    """The camera (1-6) a camera command's param 1 addresses, 0 for all: its component id (100-105) or,
    as MAVLink also allows, the number of an autopilot-attached camera (1-6)."""
    if not math.isfinite(param1):
        return 0
    target = int(param1)
    if target in CAMERA_COMPONENTS:
        return target - MAV_COMP_ID_CAMERA + 1
    return target if 1 <= target <= len(CAMERA_COMPONENTS) else 0


@dataclass(frozen=True, slots=True)
class Capture:
    """One image: index from 0, simulated time, WGS-84 position (altitude AMSL and above home), attitude."""

    image_index: int
    time_s: float
    latitude_deg: float
    longitude_deg: float
    altitude_amsl_m: float
    relative_altitude_m: float
    quaternion_wxyz: tuple[float, float, float, float]
    camera_id: int = 0


@dataclass(frozen=True, slots=True)
class CameraPose:
    """Where the vehicle is when the camera fires (WGS-84, AMSL and above-home m, local NED m)."""

    latitude_deg: float
    longitude_deg: float
    altitude_amsl_m: float
    relative_altitude_m: float
    north_m: float
    east_m: float
    quaternion_wxyz: tuple[float, float, float, float]


def requested_indices(first: float, last: float, image_count: int) -> range | None:
    """The image indices a re-request of CAMERA_IMAGE_CAPTURED asks for, or ``None`` if it is invalid.

    MAVLink camera protocol: ``first`` (REQUEST_MESSAGE param2) is the first index, -1 for all images;
    ``last`` (param3) is 0 for ``first`` alone, -1 for ``first`` and every later one, otherwise the
    last index of the range. Indices the camera never took (``>= image_count``) are invalid.
    """
    if not (math.isfinite(first) and math.isfinite(last)) or first != int(first) or last != int(last):
        return None
    start, stop = int(first), int(last)
    if start == -1:
        return range(image_count)
    if not 0 <= start < image_count:
        return None
    if stop == 0:
        return range(start, start + 1)
    if stop == -1:
        return range(start, image_count)
    if not start <= stop < image_count:
        return None
    return range(start, stop + 1)


class Camera:
    """Capture state: a single shot, an interval sequence (optionally counted), distance triggering, video."""

    def __init__(self) -> None:
        self.image_count = 0
        self.video_recording = False
        self.video_started_s: float | None = None
        self.trigger_distance_m = 0.0
        self._sequences: dict[int, list[float | int | None]] = {}  # camera id -> [interval, remaining, next]
        self._pending_single: list[int] = []
        self._last_trigger_ne: tuple[float, float] | None = None
        self.captures: list[Capture] = []
        """Every image taken, by index (the camera's storage)."""

    def capture(self, image_index: int) -> Capture | None:
        """The capture with ``image_index``, from the camera's storage, or ``None``."""
        if 0 <= image_index < len(self.captures):
            return self.captures[image_index]
        return None

    def recall(self, first: float, last: float) -> list[Capture] | None:
        """The captures a CAMERA_IMAGE_CAPTURED re-request asks for (:func:`requested_indices`)."""
        indices = requested_indices(first, last, len(self.captures))
        return None if indices is None else [self.captures[i] for i in indices]

    @property
    def capturing(self) -> bool:
        return bool(self._sequences)

    @property
    def interval_s(self) -> float:
        """The shortest interval of the running sequences (0 when none runs)."""
        return min((float(seq[0]) for seq in self._sequences.values()), default=0.0)  # type: ignore[arg-type]

    def start_images(self, now_s: float, interval_s: float, count: int, camera_id: int = 0) -> bool:
        """IMAGE_START_CAPTURE for target camera ``camera_id`` (0 = all): ``interval_s`` 0 or ``count`` 1
        is one shot; count 0 is unlimited. Each camera runs its own sequence, as separate camera
        components would."""
        if not math.isfinite(interval_s) or interval_s < 0 or count < 0:
            return False
        if interval_s == 0.0 or count == 1:
            self._pending_single.append(camera_id)
            return True
        self._sequences[camera_id] = [interval_s, None if count == 0 else count, now_s]
        return True

    def stop_images(self, camera_id: int = 0) -> None:
        if camera_id == 0:
            self._sequences.clear()
        else:
            self._sequences.pop(camera_id, None)
        self.trigger_distance_m = 0.0
        self._last_trigger_ne = None

    def set_trigger_distance(self, distance_m: float) -> None:
        self.trigger_distance_m = max(distance_m, 0.0)
        self._last_trigger_ne = None

    def start_video(self, now_s: float) -> bool:
        self.video_recording = True
        self.video_started_s = now_s
        return True

    def stop_video(self) -> bool:
        self.video_recording = False
        self.video_started_s = None
        return True

    def step(self, now_s: float, p: CameraPose) -> list[Capture]:
        """Captures due at *now_s* taken at pose *p*."""
        shots: list[int] = list(self._pending_single)
        self._pending_single = []
        for camera_id, sequence in list(self._sequences.items()):
            interval_s, remaining, next_s = sequence
            if now_s + 1e-9 >= float(next_s):  # type: ignore[arg-type]
                shots.append(camera_id)
                sequence[2] = now_s + float(interval_s)  # type: ignore[arg-type]
                if remaining is not None:
                    left = int(remaining) - 1
                    sequence[1] = left
                    if left <= 0:
                        del self._sequences[camera_id]
        last = self._last_trigger_ne
        if self.trigger_distance_m > 0 and (
            last is None or math.hypot(p.north_m - last[0], p.east_m - last[1]) >= self.trigger_distance_m
        ):
            self._last_trigger_ne = (p.north_m, p.east_m)
            shots.append(0)
        out = []
        for camera_id in shots:
            capture = Capture(
                self.image_count,
                now_s,
                p.latitude_deg,
                p.longitude_deg,
                p.altitude_amsl_m,
                p.relative_altitude_m,
                p.quaternion_wxyz,
                camera_id,
            )
            out.append(capture)
            self.captures.append(capture)
            self.image_count += 1
        return out


def capture_command(camera: Camera, command: int, params: Sequence[float], now_s: float,
                    camera_id: int = 0) -> bool | None:
    """Apply a capture command to ``camera`` at ``now_s``: IMAGE_START_CAPTURE (param 2 interval, param 3
    count), IMAGE_STOP_CAPTURE, DO_DIGICAM_CONTROL (param 5 = 1: shoot once), VIDEO_START/STOP_CAPTURE.

    ``camera_id`` is the sequence an image start or stop belongs to (0: all). True: accepted; False:
    denied (a non-finite interval, a negative count); None: not a capture command.
    """
    if command == IMAGE_START_CAPTURE:
        count = int(params[2]) if math.isfinite(params[2]) else -1
        return math.isfinite(params[1]) and camera.start_images(now_s, params[1], count, camera_id)
    if command == IMAGE_STOP_CAPTURE:
        camera.stop_images(camera_id)
        return True
    if command == DO_DIGICAM_CONTROL:
        if params[4] == 1.0:  # "shoot"
            camera.start_images(now_s, 0.0, 1)
        return True
    if command == VIDEO_START_CAPTURE:
        return camera.start_video(now_s)
    if command == VIDEO_STOP_CAPTURE:
        return camera.stop_video()
    return None
