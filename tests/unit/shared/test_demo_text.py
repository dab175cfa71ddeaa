"""`mds demo` prints what the pilot's inbox holds as a person reads it, not as a Python dict."""

from __future__ import annotations

from shared.demo import _notification_text


def test_an_approval_reads_as_a_sentence_with_units() -> None:
    note = {"kind": "mission_approved", "summary": "hv-tower-0001 approved to you",
            "facts": {"title": "hv-tower-0001", "description": "High-voltage tower",
                      "takeoff_latitude_deg": 40.453, "takeoff_longitude_deg": -3.727,
                      "scheduled_date": "2026-12-22", "estimated_duration_s": 479.2, "flights": 2,
                      "vehicle_id": "1", "vehicle_model": "dji_s1000"}}
    text = _notification_text(note)
    assert text == ("mission approved: hv-tower-0001, take-off 40.45300 N 3.72700 W, on 2026-12-22, "
                    "about 8 min in 2 flights, vehicle 1 (dji_s1000)")
    assert "{" not in text and "'" not in text


def test_a_notification_without_facts_shows_its_summary() -> None:
    assert _notification_text({"kind": "mission_cancelled", "summary": "m-1 was cancelled"}) == \
        "mission cancelled: m-1 was cancelled"
