"""The codec: messages to bytes and back, and clear errors for everything else."""

from __future__ import annotations

import pytest

from shared.bus.codec import decode, encode, encoding_of
from shared.errors import MessageError
from shared.messages import TraceHop, TraceReply, TraceRequest


def sample_request() -> TraceRequest:
    hop = TraceHop(service="definition", instance="main", pid=12, received_unix_ns=1, detail="d")
    return TraceRequest(trace_id="t1", route=["calculation"], hops=[hop], hop_timeout_s=1.5)


def test_round_trip_is_lossless() -> None:
    payload, encoding = encode(sample_request())
    assert encoding == "application/json;mds.TraceRequest/1"
    assert decode(TraceRequest, payload, encoding, "mds/k") == sample_request()


def test_other_schema_is_told_apart_from_malformed() -> None:
    payload, _ = encode(sample_request())
    with pytest.raises(MessageError, match=r"schema mds.TraceRequest/1 where mds.TraceReply/1 was expected"):
        decode(TraceReply, payload, encoding_of(TraceRequest), "mds/k")


def test_malformed_json_names_key_and_problem() -> None:
    with pytest.raises(MessageError) as info:
        decode(TraceRequest, b"{not json", encoding_of(TraceRequest), "mds/some/key")
    assert "mds/some/key" in str(info.value)
    assert "mds.TraceRequest/1" in str(info.value)


def test_invalid_field_is_named() -> None:
    with pytest.raises(MessageError, match=r"hop_timeout_s"):
        decode(TraceRequest, b'{"trace_id":"x","route":["a"],"hop_timeout_s":-1}', None, "mds/k")


def test_non_json_encoding_is_refused() -> None:
    with pytest.raises(MessageError, match="encoding"):
        decode(TraceRequest, b"{}", "text/plain", "mds/k")
