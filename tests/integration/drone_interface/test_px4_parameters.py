"""PX4 v1.16 SITL as the referee of the parameter protocol and of the prediction's default parameters.

The drone interface reads PX4's whole parameter list as a ground station does; what it reads must be
PX4's own values (integers decoded bytewise, a value set at boot seen), and the guidance defaults the
prediction flies without a vehicle must be exactly what this PX4 build reports.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest
from run_helpers import wait_for

from services.calculation.prediction import GuidanceParams
from services.drone_interface.controller import VehicleController
from services.drone_interface.link import VehicleLink
from shared.px4_sitl import Px4Sitl, px4_sitl_path

pytestmark = pytest.mark.slow

INSTANCE = 6  # own ports (14546), away from a developer's instance 0 and the e2e tests' 7


@pytest.fixture
def px4(tmp_path: Path) -> Iterator[Px4Sitl]:
    path, why = px4_sitl_path()
    if path is None:
        pytest.skip(f"PX4 SITL not available: {why}")
    sitl = Px4Sitl(path, instance=INSTANCE, speed=5.0, workdir=tmp_path / "px4",
                   params={"MPC_XY_CRUISE": 6.5, "MPC_Z_V_AUTO_UP": 2.5})
    with sitl:
        yield sitl


def test_the_drone_interface_reads_px4s_own_parameters(px4: Px4Sitl) -> None:
    link = VehicleLink(f"udpin:127.0.0.1:{px4.api_port}")
    controller = VehicleController("1", link, lambda kind, message: None)
    try:
        table = controller.parameters
        wait_for(lambda: table.complete, 60, "PX4's whole parameter list",
                 lambda: f"{len(table.values())} of {table.count}; PX4: {px4.console_tail(5)}")
        values = table.values()
        # the build's README: ~890 parameters in use; SIH quadrotor airframe 10040, system id instance + 1
        assert table.count is not None and 800 <= table.count <= 1200
        assert len(values) == table.count
        assert values["SYS_AUTOSTART"] == 10040 and values["MAV_SYS_ID"] == INSTANCE + 1
        # set at boot (run-px4 --param) and read back as set
        assert values["MPC_XY_CRUISE"] == 6.5 and values["MPC_Z_V_AUTO_UP"] == 2.5
        # every other guidance parameter is PX4 v1.16.0's default, and the prediction's defaults are those
        assert GuidanceParams.from_px4_params(values) == replace(
            GuidanceParams(), mpc_xy_cruise_m_s=6.5, mpc_z_v_auto_up_m_s=2.5)
        snapshot = controller.parameter_snapshot(("NAV_ACC_RAD", "MIS_YAW_ERR"))
        assert snapshot.values == {"NAV_ACC_RAD": 2.0, "MIS_YAW_ERR": 12.0}
        assert snapshot.system_id == INSTANCE + 1 and snapshot.complete
    finally:
        controller.close()
        link.close()
