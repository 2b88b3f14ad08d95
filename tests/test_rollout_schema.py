"""Rollout request / reply / worker info schemas and the scene model: shapes, messages, round trips (no Zenoh)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from pydantic import ValidationError

from placectl.errors import BadMessageError
from placectl.schemas.dmp import DmpSegmentModel, DmpSequenceModel, TrajectoryModel
from placectl.schemas.keys import worker_info_key, workers_info_selector
from placectl.schemas.messages import MESSAGE_TYPES
from placectl.schemas.problem import RolloutProblemModel, canonical_bytes, problem_digest
from placectl.schemas.rollout import (
    MAX_SAMPLES,
    RolloutReply,
    RolloutRequest,
    SampleResultModel,
    WorkerInfo,
)
from placectl.schemas.scene import JigPoseModel, SceneModel
from placectl.schemas.wire import decode_message, encode_message, message_json_schemas

MAX = 1 << 24
DOFS = ["x", "y", "z", "roll", "pitch", "yaw"]
N_SEG, N_DOF, N_BASIS, DT_S = 2, 6, 5, 0.008
SEG_S = ((0.0, 0.4), (0.4, 1.0))  # 50 + 75 steps -> 126 plan points
N_PARAMS = N_SEG * N_DOF * (N_BASIS + 1)  # everything learned: 72


def make_sequence(n_basis: tuple[int, ...] = (N_BASIS, N_BASIS)) -> DmpSequenceModel:
    rng = np.random.default_rng(3)
    segments = [
        DmpSegmentModel(
            start_s=a,
            end_s=b,
            tau_s=b - a,
            x0=rng.normal(size=N_DOF),
            goal=rng.normal(size=N_DOF),
            weights=rng.normal(size=(N_DOF, n)),
            centers=np.linspace(1, 0.01, n),
            widths=np.full(n, 3.0),
            K=100.0,
            D=20.0,
            alpha=4.6,
        )
        for (a, b), n in zip(SEG_S, n_basis)
    ]
    return DmpSequenceModel(
        dofs=DOFS,
        units=["m"] * 3 + ["rad"] * 3,
        frame="ur_base",
        dt_s=DT_S,
        start_velocity=np.zeros(N_DOF),
        segments=segments,
        fit_method="traj",
        source_sha256="a" * 64,
    )


def make_problem(**changes: object) -> RolloutProblemModel:
    rng = np.random.default_rng(4)
    fields: dict[str, object] = dict(
        sequence=make_sequence(),
        demo=TrajectoryModel(t0_s=0.0, dt_s=DT_S, dofs=DOFS, positions=rng.normal(size=(126, N_DOF))),
        target_end_pose=rng.normal(size=N_DOF),
        learned_weights=np.ones((N_SEG, N_DOF, N_BASIS), dtype=bool),
        learned_goals=np.ones((N_SEG, N_DOF), dtype=bool),
    )
    fields.update(changes)
    return RolloutProblemModel(**fields)


def make_request(B: int = 2, **changes: object) -> RolloutRequest:
    rng = np.random.default_rng(4)
    problem = make_problem()
    fields: dict[str, object] = dict(
        job_id="job-1",
        iteration=3,
        first_sample=8,
        problem_digest=problem_digest(problem),
        problem=problem,
        params=rng.normal(size=(B, N_PARAMS)),
    )
    fields.update(changes)
    return RolloutRequest(**fields)


def make_result(n_seg: int = N_SEG, with_pose: bool = False) -> SampleResultModel:
    return SampleResultModel(
        placed=False,
        executed=False,
        ik_fraction=0.0,
        reason="parameters are not finite numbers",
        pose_error=np.full(6, np.nan),
        peak_force_n=0.0,
        cost=1000.0,
        segment_costs=np.arange(n_seg, dtype=float),
        tool_pose=np.linspace(0, 1, 12 * 6).reshape(12, 6) if with_pose else None,
    )


def error_of(make=make_request, **changes: object) -> str:
    with pytest.raises(ValidationError) as info:
        make(**changes)
    return str(info.value)


# ---------------------------------------------------------------- request shapes


def test_valid_request_and_its_sample_count() -> None:
    req = make_request(B=3)
    assert req.n_samples == 3 and req.worlds is None and not req.include_trajectories
    assert req.problem.scene == SceneModel() and req.problem.n_learned == N_PARAMS
    assert make_request(problem=None).problem is None  # the digest alone: the worker may hold the problem


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"params": np.zeros((2, N_PARAMS - 1))},
            f"params must have {N_PARAMS} entries per sample (the problem's learned entries), got {N_PARAMS - 1}",
        ),
        ({"params": np.zeros(N_PARAMS)}, "params must be float64 of shape (B, n_learned) with 1 <= B <= 256"),
        ({"params": np.zeros((0, N_PARAMS))}, f"got float64 (0, {N_PARAMS})"),
        ({"params": np.zeros((MAX_SAMPLES + 1, N_PARAMS))}, "with 1 <= B <= 256"),
        ({"params": np.zeros((2, N_PARAMS), dtype=np.float32)}, f"got float32 (2, {N_PARAMS})"),
        ({"worlds": np.zeros((3, 6))}, "worlds must be float64 of shape (2, 6) (one per sample), got float64 (3, 6)"),
        ({"worlds": np.array([[0, 0, 0, 0, 1.0, 0.0]] * 2)}, "friction_scale and mass_scale > 0"),
        ({"worlds": np.array([[np.nan, 0, 0, 0, 1.0, 1.0]] * 2)}, "worlds must be finite"),
        ({"problem_digest": "A" * 64}, "String should match pattern"),
        ({"problem_digest": "ab"}, "String should match pattern"),
        ({"job_id": "job/*"}, "invalid job id 'job/*': use 1-64 characters of A-Z a-z 0-9 _ - ."),
        ({"iteration": -1}, "iteration"),
        ({"first_sample": -2}, "first_sample"),
    ],
)
def test_bad_requests_say_what_was_expected(changes: dict, message: str) -> None:
    assert message in error_of(**changes)


def test_shared_rows_give_each_sample_its_row_and_round_trip() -> None:
    rows = np.random.default_rng(3).normal(size=(2, N_PARAMS))
    req = make_request(
        params=rows, sample_rows=np.array([0, 0, 0, 1], dtype=np.int32), worlds=np.tile([0.0, 0, 0, 0, 1, 1], (4, 1))
    )
    assert req.n_samples == 4
    assert req.sample_params().tobytes() == np.stack([rows[0], rows[0], rows[0], rows[1]]).tobytes()
    back = decode_message(encode_message(req), RolloutRequest, max_bytes=MAX)
    assert back.sample_params().tobytes() == req.sample_params().tobytes() and back.sample_rows.dtype == np.int32
    plain = make_request(B=3)
    assert plain.sample_rows is None and plain.sample_params() is plain.params


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"sample_rows": np.array([0, 2])}, "each a row of params in [0, 2), with params holding at most B = 2"),
        ({"sample_rows": np.array([0, -1])}, "got int64 values -1..0"),
        ({"sample_rows": np.array([0])}, "with params holding at most B = 1 rows"),  # 2 rows for 1 sample
        ({"sample_rows": np.array([0.0, 1.0])}, "sample_rows must be int32 or int64"),
        ({"sample_rows": np.array([0, 1], dtype=np.uint8)}, "got uint8 values"),
        ({"sample_rows": np.zeros((2, 1), dtype=np.int32)}, "sample_rows must have shape (B,), got (2, 1)"),
        ({"sample_rows": np.zeros(257, dtype=np.int32)}, "with 1 <= B <= 256"),
        (
            {"sample_rows": np.zeros(3, dtype=np.int32), "worlds": np.zeros((2, 6))},
            "worlds must be float64 of shape (3, 6)",
        ),
    ],
)
def test_bad_shared_rows_say_what_was_expected(changes: dict, message: str) -> None:
    assert message in error_of(**changes)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"target_end_pose": np.zeros(5)}, "target_end_pose must be float64 of shape (6,), got (5,)"),
        ({"target_end_pose": np.full(6, np.nan)}, "target_end_pose contains NaN or infinite values"),
        (
            {"demo": TrajectoryModel(t0_s=0.0, dt_s=DT_S, dofs=DOFS, positions=np.zeros((125, 6)))},
            "demo must be on the sequence's plan grid: 126 rows 0.008 s apart, got 125 rows 0.008 s apart",
        ),
        (
            {"demo": TrajectoryModel(t0_s=0.0, dt_s=0.01, dofs=DOFS, positions=np.zeros((126, 6)))},
            "got 126 rows 0.01 s apart",
        ),
        ({"sequence": make_sequence((5, 6))}, "sequence segments have different basis counts [5, 6]"),
        (
            {"learned_goals": np.ones((N_SEG, N_DOF))},
            "learned_goals must be a bool array of shape (2, 6) for this sequence, got float64 (2, 6)",
        ),
        ({"learned_weights": np.ones((N_SEG, N_DOF, 4), dtype=bool)}, "got bool (2, 6, 4)"),
        ({"shaping": -1.0}, "shaping"),
        ({"force_weight": 2e6}, "force_weight"),
    ],
)
def test_bad_problems_say_what_was_expected(changes: dict, message: str) -> None:
    assert message in error_of(make_problem, **changes)


def test_sequence_must_be_a_tool_pose_sequence() -> None:
    seq = make_sequence().model_copy(update={"dofs": ["a", "b", "c", "d", "e", "f"]})
    assert "sequence.dofs must be x, y, z, roll, pitch, yaw" in error_of(make_problem, sequence=seq)


def test_nan_and_inf_parameters_pass_the_schema() -> None:
    params = np.zeros((2, N_PARAMS))
    params[0, 7], params[1, 0] = np.nan, np.inf
    back = decode_message(encode_message(make_request(params=params)), RolloutRequest, max_bytes=MAX)
    assert np.isnan(back.params[0, 7]) and np.isinf(back.params[1, 0])


def test_json_input_of_nested_lists_is_float64() -> None:
    req = make_request(params=np.zeros((1, N_PARAMS)).tolist(), worlds=[[0.0, 0, 0, 0, 1, 1]])
    assert req.params.dtype == np.float64 and req.worlds.dtype == np.float64 and req.n_samples == 1


# ---------------------------------------------------------------- scene


def test_scene_defaults_are_the_simulators() -> None:
    from placectl.schemas.convert_sim import scene_config_from_model
    from placectl.sim.scene import JigPose, SceneConfig

    assert scene_config_from_model(SceneModel()) == SceneConfig()
    assert JigPoseModel().pos_m == JigPose().pos_m and JigPoseModel().yaw_rad == JigPose().yaw_rad
    moved = scene_config_from_model(SceneModel(jig_offset_m=(0.02, 0.0, -0.01)))
    assert moved.jig_pose == JigPose().moved((0.02, 0.0, -0.01))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"jig_offset_m": (0.21, 0, 0)},
        {"jig_offset_m": (0, -0.3, 0)},
        {"jig_offset_m": (math.nan, 0, 0)},
        {"jig_offset_m": (0, 0)},
        {"jig_pose": {"pos_m": (math.inf, 0, 0)}},
        {"jig_pose": {"yaw_rad": math.nan}},
        {"extra": 1},
    ],
)
def test_bad_scenes_are_refused(kwargs: dict) -> None:
    with pytest.raises(ValidationError):
        SceneModel(**kwargs)


def test_offset_limit_is_named() -> None:
    with pytest.raises(ValidationError, match="less than or equal to 0.2"):
        SceneModel(jig_offset_m=(0.25, 0, 0))


# ---------------------------------------------------------------- wire


def test_request_round_trip_is_bitwise() -> None:
    problem = make_problem(scene=SceneModel(jig_offset_m=(0.02, 0, 0)), target_end_pose=np.arange(6.0))
    worlds = np.array([[0.001, 0, 0, 0, 1, 1], [0, 0, 0, 0.01, 1.2, 0.8]])
    req = make_request(
        problem=problem, problem_digest=problem_digest(problem), worlds=worlds, include_trajectories=True
    )
    data = encode_message(req)
    back = decode_message(data, RolloutRequest, max_bytes=MAX)
    assert encode_message(back) == data
    assert back.problem.scene.jig_offset_m == (0.02, 0.0, 0.0) and back.include_trajectories
    assert canonical_bytes(back.problem) == canonical_bytes(problem)  # a decoded problem keeps its digest
    assert problem_digest(back.problem) == req.problem_digest


def test_reply_round_trip_keeps_nan_and_trajectories() -> None:
    reply = RolloutReply(
        job_id="job-1",
        iteration=3,
        first_sample=8,
        worker_id="host-12",
        results=[make_result(), make_result(with_pose=True)],
        elapsed_s=0.25,
    )
    data = encode_message(reply)
    back = decode_message(data, RolloutReply, max_bytes=MAX)
    assert encode_message(back) == data
    assert np.isnan(back.results[0].pose_error).all() and back.results[0].tool_pose is None
    assert back.results[1].tool_pose.shape == (12, 6)


def test_a_request_is_not_a_reply() -> None:
    with pytest.raises(BadMessageError, match="expected a 'rollout_reply' message, got type 'rollout_request'"):
        decode_message(encode_message(make_request()), RolloutReply, max_bytes=MAX)


def test_bad_results_and_ids_are_refused() -> None:
    with pytest.raises(ValidationError, match="pose_error must have shape"):
        SampleResultModel.model_validate({**make_result().model_dump(), "pose_error": np.zeros(5)})
    with pytest.raises(ValidationError, match="invalid worker id"):
        RolloutReply(job_id="j", iteration=0, first_sample=0, worker_id="a b", results=[make_result()], elapsed_s=0.0)
    with pytest.raises(ValidationError, match="at least 1 item"):
        RolloutReply(job_id="j", iteration=0, first_sample=0, worker_id="w", results=[], elapsed_s=0.0)


def test_worker_info_round_trip_and_keys() -> None:
    info = WorkerInfo(
        worker_id="host-12",
        host="host",
        pid=12,
        busy=True,
        served=3,
        failed=1,
        refused=0,
        queued=2,
        max_queued=2,
        started_at=1.7e9,
        load_1m=0.5,
    )
    assert decode_message(encode_message(info), WorkerInfo, max_bytes=MAX) == info
    assert worker_info_key("host-12") == "place/worker/host-12/info"
    assert workers_info_selector() == "place/worker/*/info"


def test_message_types_are_registered_and_json_schemas_export() -> None:
    for name, cls in (
        ("rollout_request", RolloutRequest),
        ("rollout_reply", RolloutReply),
        ("worker_info", WorkerInfo),
    ):
        assert MESSAGE_TYPES[name] is cls
    schemas = message_json_schemas()
    for name in ("rollout_request", "rollout_reply", "worker_info"):
        json.dumps(schemas[name])  # JSON-serialisable
    assert {"problem_digest", "problem", "params", "worlds"} <= set(schemas["rollout_request"]["properties"])
    assert json.loads(make_request(B=1).model_dump_json())["params"][0][0] == make_request(B=1).params[0, 0]
