"""A prediction's files beside the flight plan: trajectory.csv (a header with units) and summary.json."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from shared.files import write_files_atomically

if TYPE_CHECKING:
    from services.calculation.prediction import Prediction

__all__ = [
    "CSV_COLUMNS",
    "SUMMARY_FILE",
    "TRAJECTORY_FILE",
    "prediction_files",
    "trajectory_csv_bytes",
    "write_prediction_outputs",
]

#: (header, format) of every trajectory.csv column, units in the header.
CSV_COLUMNS: tuple[tuple[str, str], ...] = (
    ("t_s", "%.3f"),
    ("east_m", "%.3f"), ("north_m", "%.3f"), ("up_m", "%.3f"),
    ("latitude_deg", "%.8f"), ("longitude_deg", "%.8f"), ("altitude_amsl_m", "%.3f"),
    ("v_east_m_s", "%.3f"), ("v_north_m_s", "%.3f"), ("v_up_m_s", "%.3f"),
    ("roll_deg", "%.3f"), ("pitch_deg", "%.3f"), ("yaw_deg", "%.3f"),
    ("thrust_n", "%.3f"), ("rotor_speed_rad_s", "%.2f"), ("power_w", "%.2f"), ("energy_wh", "%.4f"),
    ("instruction", "%d"), ("leg", "%d"), ("law", "%s"), ("flags", "%d"),
)


def trajectory_csv_bytes(prediction: Prediction) -> bytes:
    """The CSV text of the sampled trajectory: one row format applied to the columns' Python values (1.5x
    faster than ``np.savetxt`` and the per-row join it replaced, byte for byte the same text)."""
    s = prediction.samples
    ins = prediction.instructions.instructions
    legs = np.array([i.leg for i in ins])[s.instruction]
    laws = np.array([f"{i.law}:{i.phase}" for i in ins])[s.instruction]
    numeric = np.column_stack([s.t_s, s.position_enu_m, prediction.geodetic, s.velocity_enu_m_s,
                               s.roll_deg, s.pitch_deg, s.yaw_deg, s.thrust_n, s.rotor_speed_rad_s,
                               s.power_w, s.energy_wh])
    columns = [*numeric.T.tolist(), np.asarray(s.instruction).tolist(), legs.tolist(), laws.tolist(),
               np.asarray(s.flags).tolist()]
    row = ",".join(fmt for _, fmt in CSV_COLUMNS) + "\n"
    header = ",".join(name for name, _ in CSV_COLUMNS) + "\n"
    return (header + "".join(map(row.__mod__, zip(*columns, strict=True)))).encode()


TRAJECTORY_FILE = "trajectory.csv"
SUMMARY_FILE = "summary.json"


def prediction_files(prediction: Prediction) -> dict[str, bytes]:
    """File name -> content: ``trajectory.csv`` and ``summary.json``."""
    return {
        TRAJECTORY_FILE: trajectory_csv_bytes(prediction),
        SUMMARY_FILE: (prediction.summary.model_dump_json(indent=2) + "\n").encode(),
    }


def write_prediction_outputs(prediction: Prediction, out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write ``trajectory.csv`` and ``summary.json`` into ``out_dir``, all or nothing; returns their paths."""
    return write_files_atomically(out_dir, prediction_files(prediction))
