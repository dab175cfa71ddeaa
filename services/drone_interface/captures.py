"""Which images each camera reported this flight, which are missing, and which to ask for again (pure).

A MAVLink camera numbers its images from 0 (``CAMERA_IMAGE_CAPTURED.image_index``) and says how many
it took (``CAMERA_CAPTURE_STATUS.image_count``). MAVLink rides UDP, so a capture report can be lost;
the camera protocol lets a ground station ask for it again (``MAV_CMD_REQUEST_MESSAGE``, param1 263,
param2 the first index, param3 the last one or 0 for one image). A gap shows as a jump in the indices,
or, for the last images of a flight, as an image count above the highest index seen.

The ledger starts a flight at a baseline (the camera's image count when the flight starts), so images
of earlier flights are neither new nor missing. Each missing image is asked for at most
``max_requests`` times, ``retry_s`` apart; when the flight ends every image still missing gets as many
tries again, except those the camera refused. Time is passed in (monotonic seconds).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

__all__ = ["CaptureLedger", "index_ranges"]


def index_ranges(indices: list[int], max_len: int) -> list[tuple[int, int]]:
    """Sorted ``indices`` as inclusive runs ``(first, last)`` of consecutive numbers, each at most
    ``max_len`` long: ``[3, 4, 5, 9]`` -> ``[(3, 5), (9, 9)]``."""
    runs: list[tuple[int, int]] = []
    for index in sorted(set(indices)):
        if runs and index == runs[-1][1] + 1 and index - runs[-1][0] < max_len:
            runs[-1] = (runs[-1][0], index)
        else:
            runs.append((index, index))
    return runs


@dataclass
class _Camera:
    baseline: int | None = None  # first image index of this flight, if the camera told us
    seen: set[int] = field(default_factory=set)
    image_count: int = 0  # the camera's own count (CAMERA_CAPTURE_STATUS), or highest seen + 1
    asked: dict[int, tuple[int, float]] = field(default_factory=dict)  # index -> (requests, last at)
    exhausted: set[int] = field(default_factory=set)  # asked max_requests times
    refused: set[int] = field(default_factory=set)  # the camera said it does not have them

    @property
    def given_up(self) -> set[int]:
        return self.exhausted | self.refused

    def first(self) -> int | None:
        if self.baseline is not None:
            return self.baseline
        return min(self.seen) if self.seen else None

    def missing(self) -> list[int]:
        first = self.first()
        if first is None:
            return []
        return [i for i in range(first, self.image_count) if i not in self.seen]


class CaptureLedger:
    """Image indices per camera component for one flight.

    Parameters
    ----------
    retry_s
        Wall seconds before a missing image is asked for again.
    max_requests
        Requests per image before it counts as lost for good.
    max_range
        Images asked for in one request at most.
    """

    def __init__(self, *, retry_s: float = 1.0, max_requests: int = 5, max_range: int = 16) -> None:
        self.retry_s = retry_s
        self.max_requests = max_requests
        self.max_range = max_range
        self._cameras: dict[int, _Camera] = {}

    def start_flight(self, baselines: Mapping[int, int | None]) -> None:
        """Forget the last flight; ``baselines``: component -> its image count now (None: unknown)."""
        self._cameras = {component: _Camera(baseline=count, image_count=count or 0)
                         for component, count in baselines.items()}

    def baselines(self) -> dict[int, int | None]:
        """Component -> the image count this flight started at (what :meth:`start_flight` was given)."""
        return {component: c.baseline for component, c in self._cameras.items()}

    def _camera(self, component: int) -> _Camera:
        return self._cameras.setdefault(component, _Camera())

    def add(self, component: int, image_index: int) -> bool:
        """Note a reported image; True the first time it is seen this flight (publish it), False for a
        repeat or an image of an earlier flight."""
        camera = self._camera(component)
        if image_index < 0 or (camera.baseline is not None and image_index < camera.baseline):
            return False
        if image_index in camera.seen:
            return False
        camera.seen.add(image_index)
        camera.asked.pop(image_index, None)
        camera.exhausted.discard(image_index)
        camera.refused.discard(image_index)
        camera.image_count = max(camera.image_count, image_index + 1)
        return True

    def note_count(self, component: int, image_count: int) -> None:
        """The camera's own image count (CAMERA_CAPTURE_STATUS): the images up to it should be seen."""
        camera = self._camera(component)
        camera.image_count = max(camera.image_count, image_count)

    def seen(self) -> int:
        """Distinct images reported this flight, all cameras."""
        return sum(len(c.seen) for c in self._cameras.values())

    def missing(self) -> dict[int, list[int]]:
        """Component -> indices not reported (yet), including those given up on."""
        out = {component: c.missing() for component, c in self._cameras.items()}
        return {component: indices for component, indices in out.items() if indices}

    def missing_count(self) -> int:
        return sum(len(indices) for indices in self.missing().values())

    def given_up(self) -> dict[int, list[int]]:
        """Component -> indices asked for ``max_requests`` times (or refused) that never came."""
        out = {component: sorted(c.given_up) for component, c in self._cameras.items() if c.given_up}
        return out

    def due(self, now_s: float) -> list[tuple[int, int, int]]:
        """The requests to send now as ``(component, first, last)``; each one counts as sent."""
        requests: list[tuple[int, int, int]] = []
        for component, camera in sorted(self._cameras.items()):
            wanted = []
            given_up = camera.given_up
            for index in camera.missing():
                if index in given_up:
                    continue
                count, last_s = camera.asked.get(index, (0, -1e18))
                if count >= self.max_requests:
                    camera.exhausted.add(index)
                    continue
                if now_s - last_s >= self.retry_s:
                    wanted.append(index)
            for first, last in index_ranges(wanted, self.max_range):
                for index in range(first, last + 1):
                    count, _ = camera.asked.get(index, (0, 0.0))
                    camera.asked[index] = (count + 1, now_s)
                requests.append((component, first, last))
        return requests

    def ask_again(self) -> None:
        """Forget the requests made so far (not the refusals): when the flight ends, every image still
        missing gets ``max_requests`` new tries."""
        for camera in self._cameras.values():
            camera.exhausted.clear()
            camera.asked.clear()

    def refused(self, component: int, first: int, last: int) -> None:
        """The camera refused to send ``first..last`` again (it does not have them): stop asking."""
        camera = self._camera(component)
        camera.refused.update(i for i in range(first, last + 1) if i not in camera.seen)
