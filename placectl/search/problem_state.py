"""A prepared Problem (problem.py) in a checkpoint, through the wire conversions a sim worker's problem takes.

``{"rollout": RolloutProblemModel, "spread": array | None}``: everything but the spread is the rollout
problem's wire form (schemas/problem.py, ``model_dump(mode="python")``: typed arrays as raw bytes),
validated on the way back by the same pydantic model and converters (schemas/convert_problem.py,
convert_dmp.py, convert_scene.py) that check a problem coming from the wire, so the restored Problem
equals the saved one bit for bit (its rollout problem has the same digest); a rollout problem that is not
in the canonical form this module writes (an array of another dtype, say float32 where it writes float64)
is refused. Chosen over preparing the Problem again from the job's demonstration, which would need the
encoder service (another round trip, and a job could not resume while no encoder answers).

The wire does not carry the robot's simulation options: a Problem whose scene has others cannot be
checkpointed (ValueError; ``prepare`` never makes one).
"""

from __future__ import annotations

import msgpack
from pydantic import ValidationError

from placectl.errors import PlaceError
from placectl.schemas.convert_problem import problem_from_model, problem_to_model
from placectl.schemas.problem import RolloutProblemModel
from placectl.search.checkpoint import CheckpointError
from placectl.search.params import ParamLayout
from placectl.search.problem import Problem
from placectl.search.state_fields import Fields, pack_array
from placectl.sim.rollout_problem import RolloutProblem

SHARED = (
    "sequence",
    "demo_pose",
    "target_end_pose",
    "scene",
    "shaping",
    "jerk_weight",
    "force_limit_n",
    "force_weight",
)


def problem_to_doc(problem: Problem) -> dict:
    rollout = RolloutProblem(**{name: getattr(problem, name) for name in SHARED})
    return {
        "rollout": problem_to_model(rollout).model_dump(mode="python"),
        "spread": None if problem.spread is None else pack_array(problem.spread),
    }


def problem_from_doc(f: Fields) -> Problem:
    try:
        rollout = problem_from_model(RolloutProblemModel.model_validate(f.raw("rollout")))
    except (ValidationError, ValueError, PlaceError) as err:
        first = err.errors()[0] if isinstance(err, ValidationError) else {"loc": (), "msg": str(err)}
        where = ".".join(str(p) for p in first["loc"])
        raise CheckpointError(f"checkpoint field {f.path('rollout')}.{where} is not valid: {first['msg']}") from None
    size = ParamLayout.of(rollout.sequence).size
    spread = f.array("spread", shape=(size,), optional=True)
    f.done()
    problem = Problem(**{name: getattr(rollout, name) for name in SHARED}, spread=spread)
    if _packed(problem_to_doc(problem)["rollout"]) != _packed(f.raw("rollout")):
        raise CheckpointError(
            f"checkpoint field {f.path('rollout')} is not the canonical form of a problem "
            "(an array of another dtype, a value the wire model would write otherwise)"
        )
    return problem


def _packed(value: object) -> bytes:
    return msgpack.packb(value, use_bin_type=True)
