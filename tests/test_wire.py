"""The msgpack envelope: round trips with numpy arrays, and bounded, total decoding."""

from __future__ import annotations

import contextlib
import json

import msgpack
import numpy as np
import pytest
from pydantic import BaseModel

from placectl.errors import BadMessageError, DemoError, RemoteError, UnavailableError, WireCode
from placectl.schemas.dmp import DmpSegmentModel, DmpSequenceModel, TrajectoryModel
from placectl.schemas.encode import EncodeOptions, EncodeResult, ReadOptions, ReadReport
from placectl.schemas.messages import MESSAGE_TYPES, EncodeRequest
from placectl.schemas.wire import (
    MAX_DEPTH,
    MessageTooLargeError,
    decode_message,
    encode_error,
    encode_message,
    message_json_schemas,
)

MAX = 1 << 20


def make_result(n_samples: int = 50, n_basis: int = 5) -> EncodeResult:
    rng = np.random.default_rng(7)
    n_dof = 6
    segment = DmpSegmentModel(
        start_s=0.0,
        end_s=1.0,
        tau_s=1.0,
        x0=rng.normal(size=n_dof),
        goal=rng.normal(size=n_dof),
        weights=rng.normal(size=(n_dof, n_basis)),
        centers=np.linspace(1, 0.01, n_basis),
        widths=np.full(n_basis, 3.0),
        K=100.0,
        D=20.0,
        alpha=4.6,
    )
    sequence = DmpSequenceModel(
        dofs=["x", "y", "z", "roll", "pitch", "yaw"],
        units=["m"] * 3 + ["rad"] * 3,
        frame="ur_base",
        dt_s=0.008,
        start_velocity=np.zeros(n_dof),
        segments=[segment],
        fit_method="lsq",
        source_sha256="0" * 64,
    )
    demo = TrajectoryModel(t0_s=0.0, dt_s=0.008, dofs=sequence.dofs, positions=rng.normal(size=(n_samples, n_dof)))
    report = ReadReport(
        format="ur",
        rows=n_samples,
        duplicates_dropped=0,
        median_rate_hz=125.0,
        max_gap_s=0.008,
        resampled_hz=125.0,
        trimmed_start_s=0.0,
        trimmed_end_s=0.0,
        rotvec_flips=0,
        notes=["synthetic"],
    )
    return EncodeResult(sequence=sequence, demo=demo, rms={"x": 1e-4}, read=report)


def envelope(data: bytes) -> dict:
    return msgpack.unpackb(data, raw=False)


def pack(obj: object) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)


def test_result_round_trip_keeps_arrays_bit_exact() -> None:
    result = make_result()
    data = encode_message(result)
    assert envelope(data)["v"] == 1 and envelope(data)["type"] == "encode_result"
    back = decode_message(data, EncodeResult, max_bytes=MAX)
    np.testing.assert_array_equal(back.demo.positions, result.demo.positions)
    np.testing.assert_array_equal(back.sequence.segments[0].weights, result.sequence.segments[0].weights)
    assert back.demo.positions.dtype == np.float64 and not back.demo.positions.flags.writeable
    assert encode_message(back) == data


def test_request_round_trip() -> None:
    req = EncodeRequest(
        demo=b"t,x\r\n0,1\r\n\x00\xff",
        filename="demo.csv",
        options=EncodeOptions(n_basis=20, read=ReadOptions(length_unit="mm")),
    )
    back = decode_message(encode_message(req), EncodeRequest, max_bytes=MAX)
    assert back == req and isinstance(back.demo, bytes)


def test_oversize_is_refused_before_unpacking() -> None:
    with pytest.raises(MessageTooLargeError) as info:
        decode_message(b"\xc1" * 101, EncodeRequest, max_bytes=100)  # not msgpack either: size comes first
    assert info.value.wire_code is WireCode.TOO_LARGE
    assert "101 bytes exceeds the limit of 100" in str(info.value)


def test_wrong_version_names_both_versions() -> None:
    data = pack({"v": 2, "type": "encode_request", "body": {}})
    with pytest.raises(BadMessageError, match=r"version 2 not supported: expected version 1"):
        decode_message(data, EncodeRequest, max_bytes=MAX)


@pytest.mark.parametrize("v", [True, 1.0, "1", None])
def test_version_must_be_the_integer_1(v: object) -> None:
    with pytest.raises(BadMessageError, match="version"):
        decode_message(pack({"v": v, "type": "encode_request", "body": {}}), EncodeRequest, max_bytes=MAX)


def test_wrong_type_is_refused() -> None:
    data = encode_message(EncodeRequest(demo=b"x"))
    with pytest.raises(BadMessageError, match=r"expected a 'encode_result' message, got type 'encode_request'"):
        decode_message(data, EncodeResult, max_bytes=MAX)


@pytest.mark.parametrize(
    "data", [b"", b"\xc1", b"hello world", b'{"v": 1}', b"\x00", pack([1, 2, 3]), pack({"type": "x"})]
)
def test_not_a_message(data: bytes) -> None:
    with pytest.raises(BadMessageError) as info:
        decode_message(data, EncodeRequest, max_bytes=MAX)
    assert "\n" not in str(info.value)


def test_truncated_message() -> None:
    data = encode_message(make_result())
    for cut in (1, 10, len(data) // 2, len(data) - 1):
        with pytest.raises(BadMessageError, match="truncated"):
            decode_message(data[:cut], EncodeResult, max_bytes=MAX)


def test_trailing_data() -> None:
    with pytest.raises(BadMessageError, match="trailing"):
        decode_message(encode_message(EncodeRequest(demo=b"x")) + b"\x00", EncodeRequest, max_bytes=MAX)


def _with_positions(**packed: object) -> bytes:
    env = envelope(encode_message(make_result()))
    env["body"]["demo"]["positions"].update(packed)
    return pack(env)


def test_array_bytes_must_match_shape() -> None:
    data = _with_positions(data=b"\x00" * 17)
    with pytest.raises(BadMessageError) as info:
        decode_message(data, EncodeResult, max_bytes=MAX)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("invalid 'encode_result' message: demo.positions:")
    assert "17 bytes" in message


def test_huge_declared_shape_is_refused_without_allocating() -> None:
    data = _with_positions(shape=[10**9, 10**9], data=b"\x00" * 48)
    with pytest.raises(BadMessageError, match="demo.positions"):
        decode_message(data, EncodeResult, max_bytes=MAX)


def test_disallowed_dtype() -> None:
    with pytest.raises(BadMessageError, match="dtype"):
        decode_message(_with_positions(dtype="object"), EncodeResult, max_bytes=MAX)


@pytest.mark.parametrize(
    ("packed", "expected"),
    [
        ({"dtype": ["float64"]}, "dtype"),  # not a string (unhashable)
        ({"shape": [True, 3]}, "shape entries must be non-negative integers"),  # a bool is not a size
        ({"shape": [-1, 3]}, "shape entries must be non-negative integers"),
        ({"shape": [1, 2, 3, 4, 5]}, "at most 4 sizes"),
        ({"shape": [True], "data": "text"}, "shape entries"),  # the entries are checked before the data
        ({"data": "text"}, "data must be bytes"),
        ({"extra": 1}, "exactly the keys dtype, shape, data"),
    ],
)
def test_packed_array_refusals_name_the_problem(packed: dict, expected: str) -> None:
    with pytest.raises(BadMessageError, match=expected) as info:
        decode_message(_with_positions(**packed), EncodeResult, max_bytes=MAX)
    assert str(info.value).startswith("invalid 'encode_result' message: demo.positions:")


def test_a_packed_array_with_a_missing_key_is_refused() -> None:
    env = envelope(encode_message(make_result()))
    del env["body"]["demo"]["positions"]["shape"]
    with pytest.raises(BadMessageError, match="exactly the keys dtype, shape, data"):
        decode_message(pack(env), EncodeResult, max_bytes=MAX)


def test_nesting_is_bounded_at_the_limit_and_not_before() -> None:
    body = {"demo": b"x", "options": {}}
    inner: list = []
    body["options"]["split_s"] = inner
    for _ in range(MAX_DEPTH - 4):  # envelope, body, options, split_s: 4 levels; then the lists inside
        inner.append([])
        inner = inner[0]
    ok = pack({"v": 1, "type": "encode_request", "body": body})
    with pytest.raises(BadMessageError) as info:
        decode_message(ok, EncodeRequest, max_bytes=MAX)
    assert "nested more than" not in str(info.value)  # 32 levels: past the depth check, refused by the schema
    inner.append([])
    with pytest.raises(BadMessageError, match=f"nested more than {MAX_DEPTH} levels deep"):
        decode_message(pack({"v": 1, "type": "encode_request", "body": body}), EncodeRequest, max_bytes=MAX)


@pytest.mark.parametrize(
    "header",
    [
        b"\xdd\x7f\xff\xff\xff",
        b"\xdf\x7f\xff\xff\xff",
        b"\xc6\x7f\xff\xff\xff",
        b"\xdb\x7f\xff\xff\xff",
        b"\xc9\x00\x00\x00\x10\x01",
    ],
)
def test_msgpack_declared_lengths_are_bounded(header: bytes) -> None:
    """array32 / map32 / bin32 / str32 declaring 2 GiB, and an ext type: refused, nothing allocated."""
    with pytest.raises(BadMessageError):
        decode_message(header + b"\x00" * 32, EncodeRequest, max_bytes=MAX)


def test_long_arrays_beyond_the_limit_are_refused() -> None:
    data = pack({"v": 1, "type": "encode_request", "body": {"demo": b"", "options": {"split_s": [1.0] * 200}}})
    with pytest.raises(BadMessageError):
        decode_message(data, EncodeRequest, max_bytes=MAX, max_array_len=100)


def test_validation_error_is_one_line_with_location() -> None:
    data = pack({"v": 1, "type": "encode_request", "body": {"demo": b"x", "options": {"n_basis": 1, "K": -1}}})
    with pytest.raises(BadMessageError) as info:
        decode_message(data, EncodeRequest, max_bytes=MAX)
    message = str(info.value)
    assert message.startswith("invalid 'encode_request' message: options.n_basis:")
    assert "(and 1 more errors)" in message and "\n" not in message


def test_unknown_fields_are_refused() -> None:
    data = pack({"v": 1, "type": "encode_request", "body": {"demo": b"x", "evil": 1}})
    with pytest.raises(BadMessageError, match="evil"):
        decode_message(data, EncodeRequest, max_bytes=MAX)


def test_error_envelope_of_a_place_error() -> None:
    data = encode_error(DemoError("no time column; expected one of timestamp, time", source="d.csv", line=1))
    env = envelope(data)
    assert env == {"v": 1, "type": "error", "code": "bad_input", "message": env["message"]}
    with pytest.raises(RemoteError) as info:
        decode_message(data, EncodeResult, max_bytes=MAX)
    assert info.value.code is WireCode.BAD_INPUT
    assert str(info.value) == "d.csv:1: no time column; expected one of timestamp, time"


def test_error_envelope_of_anything_else_is_internal_and_one_line() -> None:
    with pytest.raises(RemoteError) as info:
        decode_message(encode_error(ZeroDivisionError("division\nby zero")), EncodeResult, max_bytes=MAX)
    assert info.value.code is WireCode.INTERNAL
    assert str(info.value) == "internal error: ZeroDivisionError: division by zero"


def test_remote_errors_keep_their_code_when_forwarded() -> None:
    forwarded = encode_error(RemoteError(WireCode.TOO_LARGE, "too big"))
    with pytest.raises(RemoteError) as info:
        decode_message(forwarded, EncodeResult, max_bytes=MAX)
    assert info.value.code is WireCode.TOO_LARGE
    assert envelope(encode_error(UnavailableError("down")))["code"] == "unavailable"


def test_unknown_error_code_becomes_internal() -> None:
    with pytest.raises(RemoteError) as info:
        decode_message(pack({"v": 1, "type": "error", "code": "weird", "message": "m"}), EncodeResult, max_bytes=MAX)
    assert info.value.code is WireCode.INTERNAL and "weird" in str(info.value)


def test_malformed_error_envelope() -> None:
    with pytest.raises(RemoteError) as info:
        decode_message(pack({"v": 1, "type": "error", "code": 3}), EncodeResult, max_bytes=MAX)
    assert info.value.code is WireCode.BAD_MESSAGE


def test_unregistered_model_is_a_type_error() -> None:
    class Stray(BaseModel):
        x: int = 1

    with pytest.raises(TypeError, match="not a registered message type"):
        encode_message(Stray())


def test_json_schemas_of_every_message() -> None:
    schemas = message_json_schemas()
    assert set(schemas) == set(MESSAGE_TYPES) >= {"encode_request", "encode_result"}
    for schema in schemas.values():
        json.dumps(schema)  # plain JSON
        assert schema["type"] == "object"
    assert "demo" in schemas["encode_request"]["properties"]


def test_random_corruption_only_ever_raises_bad_message() -> None:
    data = bytearray(encode_message(make_result(n_samples=5, n_basis=3)))
    rng = np.random.default_rng(12345)
    for _ in range(500):
        corrupt = bytearray(data)
        for pos in rng.integers(0, len(corrupt), size=rng.integers(1, 4)):
            corrupt[pos] = int(rng.integers(0, 256))
        with contextlib.suppress(BadMessageError, RemoteError):
            decode_message(bytes(corrupt), EncodeResult, max_bytes=MAX)


def test_an_error_envelope_sent_as_a_request_is_answered_as_a_bad_message_by_every_service() -> None:
    from placectl.encoder.service import handle_request as encoder_handle
    from placectl.encoder.settings import parse_settings as encoder_settings
    from placectl.errors import RefusedError
    from placectl.schemas.rollout import RolloutRequest
    from placectl.schemas.wire import decode_request, encode_error
    from placectl.sim_worker.service import handle_request as worker_handle
    from placectl.sim_worker.settings import parse_settings as worker_settings

    forged = encode_error(RefusedError("the sender's own words"))
    with pytest.raises(BadMessageError, match="a request is never an error"):
        decode_request(forged, RolloutRequest, max_bytes=1 << 20)
    replies = [
        worker_handle(forged, worker_settings(["--worker-id", "w"]), lambda req: []),
        encoder_handle(forged, encoder_settings([]), lambda *a, **k: None),
    ]
    for ok, reply in replies:
        assert not ok
        with pytest.raises(RemoteError) as err:
            decode_message(reply, EncodeResult, max_bytes=1 << 20)
        assert err.value.code == WireCode.BAD_MESSAGE and "sender's own words" not in str(err.value)
