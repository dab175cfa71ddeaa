"""The MAVLink camera protocol's messages of a :class:`~shared.mavlink.camera.Camera` (pymavlink, dialect
common): what the simulated vehicle's camera and the onboard MAVLink camera both send."""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from shared.mavlink.camera import Camera, Capture

__all__ = ["capture_status", "heartbeat", "image_captured", "information", "settings", "storage"]

_VENDOR, _MODEL = "MDS", "SimCam 20MP"


def _fixed(text: str, size: int) -> list[int]:
    raw = text.encode("ascii")[:size]
    return list(raw) + [0] * (size - len(raw))


def heartbeat() -> Any:
    """A camera component's HEARTBEAT (MAV_TYPE_CAMERA, no autopilot)."""
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_CAMERA, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
    )


def image_captured(c: Capture) -> Any:
    """CAMERA_IMAGE_CAPTURED of ``c``, stamped on the clock the capture was taken on (``c.time_s``)."""
    return mavlink.MAVLink_camera_image_captured_message(
        round(c.time_s * 1000) & 0xFFFFFFFF,
        0,
        c.camera_id,
        round(c.latitude_deg * 1e7),
        round(c.longitude_deg * 1e7),
        round(c.altitude_amsl_m * 1000),
        round(c.relative_altitude_m * 1000),
        list(c.quaternion_wxyz),
        c.image_index,
        1,
        f"img_{c.image_index:05d}.jpg".encode(),
    )


def information(time_boot_ms: int) -> Any:
    """CAMERA_INFORMATION: a 20 MP still and video camera (1" sensor, 8.8 mm lens)."""
    flags = mavlink.CAMERA_CAP_FLAGS_CAPTURE_IMAGE | mavlink.CAMERA_CAP_FLAGS_CAPTURE_VIDEO
    return mavlink.MAVLink_camera_information_message(
        time_boot_ms, _fixed(_VENDOR, 32), _fixed(_MODEL, 32), 0x01000000, 8.8, 13.2, 8.8, 5472, 3648, 0,
        flags, 0, b"", 0, 0,
    )


def settings(time_boot_ms: int) -> Any:
    return mavlink.MAVLink_camera_settings_message(
        time_boot_ms, mavlink.CAMERA_MODE_IMAGE, 1.0, float("nan"), 0
    )


def storage(time_boot_ms: int) -> Any:
    return mavlink.MAVLink_storage_information_message(
        time_boot_ms, 1, 1, mavlink.STORAGE_STATUS_READY, 64000.0, 100.0, 63900.0, 90.0, 60.0, 0, b"", 0
    )


def capture_status(camera: Camera, time_boot_ms: int, now_s: float) -> Any:
    """CAMERA_CAPTURE_STATUS: sequence running (interval or not), video, images taken so far."""
    rec_ms = 0 if camera.video_started_s is None else int((now_s - camera.video_started_s) * 1000)
    image_status = 3 if camera.capturing and camera.interval_s > 0 else (1 if camera.capturing else 0)
    return mavlink.MAVLink_camera_capture_status_message(
        time_boot_ms, image_status, int(camera.video_recording), camera.interval_s, rec_ms, 63900.0,
        camera.image_count, 0,
    )
