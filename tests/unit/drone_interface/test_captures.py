"""The capture ledger: gaps in image indices and the camera's own count become requests, each bounded."""

from __future__ import annotations

from services.drone_interface.captures import CaptureLedger, index_ranges

CAM = 100


def test_index_ranges_split_at_gaps_and_at_the_length_limit() -> None:
    assert index_ranges([], 4) == []
    assert index_ranges([9, 3, 4, 5, 4], 4) == [(3, 5), (9, 9)]
    assert index_ranges(list(range(10)), 4) == [(0, 3), (4, 7), (8, 9)]
    assert index_ranges([1, 2], 1) == [(1, 1), (2, 2)]


def test_a_jump_in_the_indices_is_missing_until_the_image_comes() -> None:
    ledger = CaptureLedger()
    ledger.start_flight({CAM: 10})  # images 0-9 belong to an earlier flight
    assert ledger.add(CAM, 10) and ledger.add(CAM, 13)
    assert ledger.missing() == {CAM: [11, 12]}
    assert ledger.due(0.0) == [(CAM, 11, 12)]
    assert ledger.add(CAM, 12) and not ledger.add(CAM, 12), "a repeat is not new"
    assert not ledger.add(CAM, 3), "an earlier flight's image is not this flight's"
    assert ledger.missing() == {CAM: [11]}
    assert ledger.seen() == 3 and ledger.missing_count() == 1


def test_the_last_images_show_only_in_the_cameras_count() -> None:
    ledger = CaptureLedger()
    ledger.start_flight({CAM: 0})
    for index in range(5):
        ledger.add(CAM, index)
    assert ledger.missing() == {}
    ledger.note_count(CAM, 7)
    assert ledger.missing() == {CAM: [5, 6]}
    ledger.note_count(CAM, 6)  # a stale count never shrinks what is expected
    assert ledger.missing() == {CAM: [5, 6]}


def test_the_first_image_of_a_flight_counts_only_with_a_baseline() -> None:
    known = CaptureLedger()
    known.start_flight({CAM: 4})
    known.add(CAM, 6)
    assert known.missing() == {CAM: [4, 5]}
    unknown = CaptureLedger()
    unknown.start_flight({CAM: None})
    unknown.add(CAM, 6)
    assert unknown.missing() == {}, "without the camera's count the flight starts at the first image seen"


def test_requests_wait_retry_s_and_give_up_after_max_requests() -> None:
    ledger = CaptureLedger(retry_s=1.0, max_requests=2)
    ledger.start_flight({CAM: 0})
    ledger.add(CAM, 3)
    assert ledger.due(0.0) == [(CAM, 0, 2)]
    assert ledger.due(0.5) == [], "asked 0.5 s ago: not again yet"
    assert ledger.due(1.0) == [(CAM, 0, 2)]
    assert ledger.due(2.0) == []
    assert ledger.given_up() == {CAM: [0, 1, 2]}
    assert ledger.missing() == {CAM: [0, 1, 2]}, "given up is still missing"
    ledger.add(CAM, 1)  # late after all
    assert ledger.given_up() == {CAM: [0, 2]} and ledger.missing() == {CAM: [0, 2]}


def test_a_refused_range_is_not_asked_for_again() -> None:
    ledger = CaptureLedger()
    ledger.start_flight({CAM: 0})
    ledger.add(CAM, 2)
    assert ledger.due(0.0) == [(CAM, 0, 1)]
    ledger.refused(CAM, 0, 1)
    assert ledger.due(5.0) == [] and ledger.given_up() == {CAM: [0, 1]}


def test_long_gaps_go_out_in_bounded_requests_per_camera() -> None:
    ledger = CaptureLedger(max_range=16)
    ledger.start_flight({CAM: 0, 101: 0})
    ledger.add(CAM, 40)
    ledger.add(101, 1)
    assert ledger.due(0.0) == [(CAM, 0, 15), (CAM, 16, 31), (CAM, 32, 39), (101, 0, 0)]


def test_after_the_flight_what_was_given_up_is_asked_for_again_but_not_what_was_refused() -> None:
    ledger = CaptureLedger(retry_s=1.0, max_requests=1)
    ledger.start_flight({CAM: 0})
    ledger.add(CAM, 4)
    assert ledger.due(0.0) == [(CAM, 0, 3)]
    ledger.refused(CAM, 0, 0)
    assert ledger.due(1.0) == [] and ledger.given_up() == {CAM: [0, 1, 2, 3]}
    ledger.ask_again()
    assert ledger.due(1.0) == [(CAM, 1, 3)]
