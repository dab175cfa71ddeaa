"""The drone interface's flight journal: written whole, read back as written, a bad file set aside."""

from __future__ import annotations

import json
from pathlib import Path

from run_helpers import photo_mission

from services.drone_interface.journal import FlightJournal, JournalStore


def journal(vehicle: str = "7", phase: str = "flying") -> FlightJournal:
    return FlightJournal(vehicle_id=vehicle, mission_id="m-1", phase=phase,
                         mission=photo_mission("m-1", 50.0), recording_first="/r/m-1.mcap",
                         recording_segments=2, camera_baselines={100: 4, 101: None})


def test_a_journal_reads_back_as_written_and_clears(tmp_path: Path) -> None:
    store = JournalStore(tmp_path / "di")
    assert store.load("7") is None
    kept = journal()
    store.save(kept)
    assert store.load("7") == kept
    assert store.load("7").camera_baselines == {100: 4, 101: None}
    assert [p.name for p in (tmp_path / "di").iterdir()] == ["vehicle-7.json"], "no temporary file left"
    store.save(kept.model_copy(update={"recording_segments": 3}))
    assert store.load("7").recording_segments == 3
    store.clear("7")
    assert store.load("7") is None
    store.clear("7")  # clearing nothing is fine


def test_a_damaged_or_foreign_journal_is_set_aside_not_trusted(tmp_path: Path, caplog) -> None:
    store = JournalStore(tmp_path)
    path = tmp_path / "vehicle-7.json"
    text = journal().model_dump_json()
    path.write_text(text[: len(text) // 2])  # cut half-way (a disk that filled, an editor)
    assert store.load("7") is None
    assert not path.exists() and (tmp_path / "vehicle-7.json.bad").exists()
    assert "unreadable" in caplog.text
    path.write_text(journal(vehicle="8").model_dump_json())
    assert store.load("7") is None and "vehicle '8'" in caplog.records[-1].error
    record = json.loads(journal().model_dump_json())
    record["phase"] = "landed"
    path.write_text(json.dumps(record))
    assert store.load("7") is None and "phase" in caplog.records[-1].error
