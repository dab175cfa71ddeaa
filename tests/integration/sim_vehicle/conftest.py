"""A real simulated vehicle on UDP 127.0.0.1 for the integration tests (its own thread, stopped at
teardown)."""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import pytest

from services.sim_vehicle.vehicle import SimVehicleConfig, VehicleState, run_vehicle


class RunningVehicle:
    def __init__(self, config: SimVehicleConfig) -> None:
        self.config = config
        self.states: list[VehicleState] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(
            target=run_vehicle, args=(config, self.stop, self.states.append), name="sim-vehicle", daemon=True
        )

    @property
    def last(self) -> VehicleState | None:
        return self.states[-1] if self.states else None


@contextmanager
def running_vehicle(**config: object) -> Iterator[RunningVehicle]:
    vehicle = RunningVehicle(SimVehicleConfig(gcs_port=None, **config))  # type: ignore[arg-type]
    vehicle.thread.start()
    try:
        yield vehicle
    finally:
        vehicle.stop.set()
        vehicle.thread.join(timeout=5.0)
        assert not vehicle.thread.is_alive(), "vehicle thread did not stop within 5 s"


@pytest.fixture
def vehicle_factory() -> Callable[..., object]:
    return running_vehicle
