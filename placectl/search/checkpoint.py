"""A learner's checkpoint as bytes: a versioned pickle, optionally signed, read back by a restricted unpickler.

    b"PLCKPT" | version (1 byte) | signed (1 byte) | HMAC-SHA256 (32 bytes, only if signed) | pickle

What goes in is the learner's whole state (``loop.LearnRun``: optimiser, random generator, counters,
history; the service adds the prepared ``Problem``), pickled in one call so that objects shared inside
it stay shared (CmaEs keeps a reference to the run's generator).

Trust: unpickling runs code chosen by whoever wrote the bytes. The gateway keeps a checkpoint only from
the learner that holds the job, but learner ids are not authenticated, so:

- :class:`_Unpickler` resolves only the exact globals a LearnRun / Problem needs (ALLOWED_GLOBALS, found
  by recording real checkpoints of every optimiser), classes and functions of the ``cma`` package (which
  of them a CMA state holds depends on its options and dimension: TPA step-size control, samplers, ...),
  and ``getattr`` only for CmaEs's ``_randn`` (the bound method cma keeps in its options). This stops
  accidental or casual misuse, not a determined attacker: cma's objects evaluate option strings, so a
  crafted CMA state can still run code.
- with a ``key`` (``PLACE_LEARNER_CHECKPOINT_KEY``, the same on every learner) checkpoints are signed
  and a checkpoint without a valid signature is refused before anything is unpickled. That is the real
  guard; otherwise keep Zenoh closed to strangers (TLS / ACL, docs/design.md, Zenoh).

A refused or unreadable checkpoint raises :class:`CheckpointError` (one line); the learner then starts
the job again from the beginning (same seed: same result, only later).
"""

from __future__ import annotations

import hashlib
import hmac
import io
import pickle
import types

MAGIC = b"PLCKPT"
VERSION = 2  # 2: a SceneConfig holds its scene file (issue 14); 1: the cover built in code
SIG_BYTES = 32
PROTOCOL = 5

_NUMPY_CORE = ("numpy._core", "numpy.core")  # numpy 2 / numpy 1 module names in pickles
ALLOWED_GLOBALS: frozenset[tuple[str, str]] = frozenset(
    {("builtins", "slice"), ("builtins", "range"), ("numpy", "dtype"), ("numpy", "ndarray"), ("numpy.linalg", "eigh")}
    | {
        (f"{core}.{mod}", name)
        for core in _NUMPY_CORE
        for mod, name in (("multiarray", "_reconstruct"), ("multiarray", "scalar"), ("numeric", "_frombuffer"))
    }
    | {
        ("numpy.random._pickle", "__generator_ctor"),
        ("numpy.random._pickle", "__bit_generator_ctor"),
        ("numpy.random._pickle", "__randomstate_ctor"),
        ("numpy.random._pcg64", "PCG64"),
        ("numpy.random.bit_generator", "SeedSequence"),
        ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"),
    }
    | {("placectl.search.loop", n) for n in ("LearnRun", "LearnConfig", "Progress")}
    | {("placectl.search.optimizers", n) for n in ("ThesisPgpe", "ModernPgpe", "ClipUpState", "CmaEs")}
    | {
        ("placectl.search.params", "ParamLayout"),
        ("placectl.search.pgpe_thesis", "PgpeConfig"),
        ("placectl.search.pgpe_thesis", "PgpeState"),
        ("placectl.search.problem", "Problem"),
        ("placectl.dmp.dmp", "DmpSegment"),
        ("placectl.dmp.dmp", "DmpSequence"),
        ("placectl.scenes.bundle", "SceneBundle"),
        *(
            ("placectl.scenes.description", n)
            for n in ("SceneDescription", "Mesh", "JointCondition", "PointsCondition", "ContactCondition", "Operator")
        ),
        ("placectl.sim.robot_model", "Ur5SimOptions"),
        ("placectl.sim.scene", "JigPose"),
        ("placectl.sim.scene", "SceneConfig"),
    }
)


class CheckpointError(ValueError):
    """A checkpoint that cannot be used (not one, another version, bad signature, unknown content)."""


def _safe_getattr(obj: object, name: str) -> object:
    from placectl.search.optimizers import CmaEs

    if type(obj) is CmaEs and name == "_randn":
        return obj._randn
    raise CheckpointError(f"checkpoint asks for attribute {name!r} of a {type(obj).__name__}: not allowed")


class _Unpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> object:
        if (module, name) == ("builtins", "getattr"):
            return _safe_getattr
        if (module, name) in ALLOWED_GLOBALS:
            return super().find_class(module, name)
        if module.split(".")[0] == "cma" and "." not in name:  # which cma classes appear depends on cma's options
            found = super().find_class(module, name)
            if isinstance(found, type) or (
                isinstance(found, types.FunctionType) and found.__module__.startswith("cma")
            ):
                return found
        raise CheckpointError(f"checkpoint refers to {module}.{name}, which a learner checkpoint never holds")


def _sign(key: bytes, body: bytes) -> bytes:
    return hmac.new(key, MAGIC + bytes([VERSION]) + body, hashlib.sha256).digest()


def dumps(obj: object, key: bytes | None = None) -> bytes:
    """``obj`` as checkpoint bytes; signed with ``key`` if given."""
    body = pickle.dumps(obj, protocol=PROTOCOL)
    if key:
        return MAGIC + bytes([VERSION, 1]) + _sign(key, body) + body
    return MAGIC + bytes([VERSION, 0]) + body


def loads(data: bytes, key: bytes | None = None) -> object:
    """The object of checkpoint bytes. With ``key``, only a checkpoint signed with it is accepted."""
    head = len(MAGIC) + 2
    if len(data) < head or not data.startswith(MAGIC):
        raise CheckpointError("not a placectl learner checkpoint (no PLCKPT header)")
    version, signed = data[len(MAGIC)], data[len(MAGIC) + 1]
    if version != VERSION:
        raise CheckpointError(f"checkpoint format version {version}, this learner reads version {VERSION}")
    body = data[head + SIG_BYTES :] if signed else data[head:]
    if key:
        if not signed:
            raise CheckpointError("checkpoint is not signed, and this learner has a checkpoint key: refused")
        if not hmac.compare_digest(data[head : head + SIG_BYTES], _sign(key, body)):
            raise CheckpointError("checkpoint signature does not match this learner's checkpoint key: refused")
    try:
        return _Unpickler(io.BytesIO(body)).load()
    except CheckpointError:
        raise
    except Exception as err:  # noqa: BLE001 - truncated or corrupt bytes
        raise CheckpointError(f"checkpoint cannot be read: {type(err).__name__}: {err}") from None
