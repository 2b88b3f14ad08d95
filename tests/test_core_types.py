"""Laws of the core's frozen types (DmpSegment, DmpSequence, SampleResult, JigPose, SceneConfig) and their
one converter per message family: shapes and dtypes checked when built, read-only arrays, exact round trips."""

from __future__ import annotations

from dataclasses import astuple, replace

import msgpack
import numpy as np
import pytest
from pydantic import ValidationError

from placectl.dmp.dmp import DmpConstants, DmpSegment, DmpSequence, basis_centers_widths, sequence_digest
from placectl.dmp.pose import ANGLE_DOF_MASK, ANGLE_DOFS, N_POSE_DOF, POSE_DOFS, POSE_UNITS
from placectl.errors import InputError, ShapeError
from placectl.frozen import frozen_array
from placectl.schemas.convert_dmp import (
    pose_trajectory_to_model,
    segment_to_model,
    sequence_from_model,
    sequence_to_model,
)
from placectl.schemas.dmp import DmpSegmentModel, DmpSequenceModel
from placectl.schemas.rollout import SampleResultModel
from placectl.sim.sample_result import SampleResult

N_BASIS = 7


def segment(n_dof: int = N_POSE_DOF, rng: np.random.Generator | None = None, start_s: float = 0.0) -> DmpSegment:
    rng = np.random.default_rng(1) if rng is None else rng
    c = DmpConstants(n_basis=N_BASIS)
    centers, widths = basis_centers_widths(c)
    return DmpSegment(
        start_s,
        start_s + 0.4,
        0.4,
        rng.normal(size=n_dof),
        rng.normal(size=n_dof),
        rng.normal(size=(n_dof, N_BASIS)),
        centers,
        widths,
        c.K,
        c.D,
        c.alpha,
    )


def sequence(n_seg: int = 2) -> DmpSequence:
    rng = np.random.default_rng(2)
    segs = tuple(segment(rng=rng, start_s=0.4 * k) for k in range(n_seg))
    return DmpSequence(
        segs, segs[0].x0, rng.normal(size=N_POSE_DOF), 0.008, POSE_DOFS, POSE_UNITS, "ur_base", "traj", "a" * 64
    )


def result(n_seg: int = 2, T: int = 11) -> SampleResult:
    rng = np.random.default_rng(3)
    return SampleResult(
        placed=False,
        executed=True,
        ik_fraction=0.5,
        reason="IK stopped at waypoint 5",
        pose_error=rng.normal(size=6),
        peak_force_n=3.5,
        cost=12.0,
        segment_costs=rng.normal(size=n_seg),
        tool_pose=rng.normal(size=(T, 6)),
    )


def through_msgpack(model):
    """A wire model packed as it crosses Zenoh and decoded again (arrays: raw little-endian bytes)."""
    return type(model).model_validate(msgpack.unpackb(msgpack.packb(model.model_dump(), use_bin_type=True)))


def arrays_of(value: object) -> list[np.ndarray]:
    if isinstance(value, DmpSequence):
        return [value.start_pos, value.start_vel] + [a for s in value.segments for a in arrays_of(s)]
    return [v for v in vars(value).values() if isinstance(v, np.ndarray)]


def test_one_pose_convention() -> None:
    assert POSE_DOFS == ("x", "y", "z", "roll", "pitch", "yaw") and N_POSE_DOF == 6
    assert [POSE_DOFS[i] for i in np.flatnonzero(ANGLE_DOF_MASK)] == list(POSE_DOFS[ANGLE_DOFS])
    assert all(u == ("rad" if a else "m") for u, a in zip(POSE_UNITS, ANGLE_DOF_MASK))
    from placectl.schemas import problem
    from placectl.sim import evaluate, precheck

    assert problem.dofs_of("rpy") is POSE_DOFS and evaluate.POSE_DOFS is POSE_DOFS and precheck.POSE_DOFS is POSE_DOFS


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: replace(segment(), x0=np.zeros(5)), "DmpSegment.x0 must have shape (6,), got (5,)"),
        (lambda: replace(segment(), goal=np.zeros((6, 1))), "DmpSegment.goal must have shape (6,), got (6, 1)"),
        (
            lambda: replace(segment(), weights=np.zeros(6)),
            "DmpSegment.weights must have shape (n_dof, n_basis), got (6,)",
        ),
        (lambda: replace(segment(), centers=np.zeros(3)), "DmpSegment.centers must have shape (7,), got (3,)"),
        (lambda: replace(segment(), widths=np.zeros(8)), "DmpSegment.widths must have shape (7,), got (8,)"),
        (lambda: replace(sequence(), start_vel=np.zeros(3)), "DmpSequence.start_vel must have shape (6,), got (3,)"),
        (lambda: replace(sequence(), start_pos=np.zeros(7)), "DmpSequence.start_pos must have shape (6,), got (7,)"),
        (lambda: replace(sequence(), units=("m",)), "DmpSequence.units must name one unit per DoF (6), got 1"),
        (lambda: replace(sequence(), segments=()), "DmpSequence.segments must hold at least one segment, got none"),
        (
            lambda: replace(sequence(), segments=(segment(), segment(n_dof=5))),
            "DmpSequence.segments[1].weights must have shape (6, n_basis) (one row per DoF), got (5, 7)",
        ),
        (lambda: replace(result(), pose_error=np.zeros(5)), "SampleResult.pose_error must have shape (6,), got (5,)"),
        (
            lambda: replace(result(), segment_costs=np.zeros((2, 1))),
            "SampleResult.segment_costs must have shape (n_seg,), got (2, 1)",
        ),
        (
            lambda: replace(result(), tool_pose=np.zeros((4, 5))),
            "SampleResult.tool_pose must have shape (T, 6), got (4, 5)",
        ),
    ],
)
def test_a_wrong_shape_is_refused_naming_the_field(build, message: str) -> None:
    with pytest.raises(ShapeError) as info:
        build()
    assert str(info.value) == message and "\n" not in str(info.value)
    assert isinstance(info.value, InputError)


@pytest.mark.parametrize(
    ("value", "dtype"),
    [(np.zeros(6, dtype=complex), "complex128"), (np.zeros(6, dtype=bool), "bool"), (["a"] * 6, "str32")],
)
def test_a_wrong_dtype_is_refused_naming_the_field(value: object, dtype: str) -> None:
    with pytest.raises(
        ShapeError, match=rf"SampleResult.pose_error must be an array of real numbers \(float64\), got dtype {dtype}"
    ):
        replace(result(), pose_error=value)


def test_scene_types_check_their_fields() -> None:
    from placectl.sim.scene import JigPose, SceneConfig

    with pytest.raises(ShapeError, match=r"JigPose.pos_m must have shape \(3,\), got \(2,\)"):
        JigPose((0.4, 0.1))
    with pytest.raises(ShapeError, match=r"JigPose.moved offset_m must have shape \(3,\), got \(2,\)"):
        JigPose().moved((0.01, 0.0))
    with pytest.raises(ShapeError, match="SceneConfig.jig_pose must be a JigPose, got tuple"):
        SceneConfig(jig_pose=(0.4, 0.1, 0.2))
    pose = JigPose(np.array([0.4, -0.1, 0.2]), np.float64(0.3))
    assert pose == JigPose((0.4, -0.1, 0.2), 0.3) and type(pose.pos_m) is tuple and hash(SceneConfig(jig_pose=pose))


@pytest.mark.parametrize("build", [segment, sequence, result])
def test_arrays_are_read_only_float64_copies(build) -> None:
    value = build()
    for arr in arrays_of(value):
        assert arr.dtype == np.float64 and not arr.flags.writeable
        with pytest.raises(ValueError, match="read-only"):
            arr[...] = 0.0


def test_building_copies_a_writeable_input_once_and_takes_a_frozen_one_as_is() -> None:
    pose_error = np.arange(6.0)
    r = replace(result(), pose_error=pose_error)
    pose_error[0] = 99.0  # the caller's array is its own
    assert r.pose_error[0] == 0.0 and r.pose_error is not pose_error
    again = replace(r, cost=1.0)  # a new value from a core one: no copy (the sim worker's hot path)
    assert again.pose_error is r.pose_error and again.tool_pose is r.tool_pose
    ints = frozen_array([1, 2, 3], "X.a", (3,))
    assert ints.dtype == np.float64 and frozen_array(ints, "X.a", ("n",)) is ints
    view = np.zeros(6)
    ro_view = view[:]
    ro_view.flags.writeable = False  # read-only, but its base is not: copied
    assert replace(r, pose_error=ro_view).pose_error is not ro_view


def test_sequence_round_trip_core_wire_core_is_exact() -> None:
    seq = sequence(3)
    model = sequence_to_model(seq)
    back = sequence_from_model(model)
    assert sequence_digest(back) == sequence_digest(seq)
    wire = through_msgpack(model)
    assert sequence_digest(sequence_from_model(wire)) == sequence_digest(seq)
    assert all(not a.flags.writeable for a in arrays_of(sequence_from_model(wire)))


def test_result_round_trip_core_wire_core_is_exact() -> None:
    from placectl.schemas.convert_sim import result_from_model, result_to_model

    r = result()
    back = result_from_model(through_msgpack(result_to_model(r, include_trajectory=True)))
    for name, value in vars(r).items():
        if isinstance(value, np.ndarray):
            assert getattr(back, name).tobytes() == value.tobytes() and getattr(back, name).shape == value.shape
        else:
            assert getattr(back, name) == value and type(getattr(back, name)) is type(value)
    assert result_from_model(result_to_model(r)).tool_pose.shape == (0, 6)


def test_a_result_of_fields_is_the_constructors_value_and_takes_the_fast_way_only_for_final_fields() -> None:
    from placectl.schemas.convert_sim import result_from_model, result_to_model

    r = result()
    wire = through_msgpack(result_to_model(r, include_trajectory=True))
    fast = result_from_model(wire)
    slow = SampleResult(**dict(wire.__dict__))
    for name, value in vars(slow).items():
        got = getattr(fast, name)
        assert got.tobytes() == value.tobytes() if isinstance(value, np.ndarray) else got == value
        assert type(got) is type(value)
    assert fast.pose_error is wire.pose_error  # taken as it is: read-only float64 from the wire's bytes
    odd = dict(vars(r), segment_costs=np.arange(3), placed=1, cost=2)  # an int array, int scalars: converted
    made = SampleResult.of_fields(odd)
    assert made.segment_costs.dtype == np.float64 and not made.segment_costs.flags.writeable
    assert made.placed is True and type(made.cost) is float
    view = np.zeros(6)
    ro = view[:]
    ro.setflags(write=False)  # read-only, but its base can still be written: copied, as the constructor does
    assert SampleResult.of_fields(dict(vars(r), pose_error=ro)).pose_error is not ro
    with pytest.raises(ShapeError, match=r"pose_error must have shape \(6,\), got \(5,\)"):
        SampleResult.of_fields(dict(vars(r), pose_error=np.zeros(5)))
    with pytest.raises(TypeError):
        SampleResult.of_fields({**vars(r), "extra": 1})


def test_scene_round_trip_core_wire_core_is_exact() -> None:
    from placectl.schemas.convert_sim import scene_config_from_model, scene_to_model
    from placectl.sim.scene import JigPose, SceneConfig

    for config in (SceneConfig(), SceneConfig(jig_pose=JigPose((0.4, -0.25, 0.12), 0.4).moved((0.02, 0, 0)))):
        assert scene_config_from_model(scene_to_model(config)) == config


def test_a_result_rebuilt_from_its_field_values_is_checked_and_read_only() -> None:
    """How a local process pool sends results back (search/local_eval.py): plain values, rebuilt here."""
    from placectl.schemas.convert_sim import result_to_model

    values = astuple(result())
    writable = [np.array(v) if isinstance(v, np.ndarray) else v for v in values]
    back = SampleResult(*writable)
    assert all(not a.flags.writeable for a in arrays_of(back))
    assert msgpack.packb(result_to_model(back).model_dump()) == msgpack.packb(result_to_model(result()).model_dump())
    with pytest.raises(ShapeError, match="pose_error"):
        SampleResult(*[np.zeros(5) if i == 4 else v for i, v in enumerate(values)])  # 4: pose_error


def test_the_wire_models_apply_the_core_laws() -> None:
    from placectl.schemas.convert_sim import result_to_model

    good = segment_to_model(segment())
    with pytest.raises(ValidationError, match=r"DmpSegmentModel.x0 must have shape \(6,\), got \(5,\)"):
        DmpSegmentModel.model_validate({**good.model_dump(), "x0": np.zeros(5)})
    with pytest.raises(ValidationError, match=r"DmpSequenceModel.start_velocity must have shape \(6,\), got \(2,\)"):
        DmpSequenceModel.model_validate({**sequence_to_model(sequence()).model_dump(), "start_velocity": np.zeros(2)})
    no_pose = {**result_to_model(result()).model_dump(), "tool_pose": np.zeros(3)}
    with pytest.raises(ValidationError, match=r"SampleResultModel.tool_pose must have shape \(T, 6\), got \(3,\)"):
        SampleResultModel.model_validate(no_pose)
    demo = pose_trajectory_to_model(np.zeros((4, 6)), 0.008)
    assert demo.dofs == list(POSE_DOFS) and demo.positions.dtype == np.float64
