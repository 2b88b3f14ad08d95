"""Checkpoints trust nothing (placectl/search/checkpoint.py, state_fields.py, run_state.py, cma_state.py): no
pickle anywhere on a path from the wire or the store (a source scan), and a checkpoint that was flipped,
truncated, of another version, signed with another key, or forged with a valid digest but a field unknown,
missing, of the wrong type or dtype (an object array among them) is refused with one CheckpointError line.
Forged checkpoints are made the way a writer of the job store without the key could: decode, change,
encode with a fresh digest. No Zenoh, no MuJoCo."""

from __future__ import annotations

import copy
import hashlib
import re
from pathlib import Path

import msgpack
import numpy as np
import pytest

from placectl.search.checkpoint import HEAD_BYTES, MAGIC, VERSION, CheckpointError, dumps, loads
from placectl.search.loop import LearnConfig, LearnRun
from placectl.search.optimizers import make_optimizer
from placectl.search.params import ParamLayout
from placectl.search.state_fields import pack_array

ROOT = Path(__file__).resolve().parents[1]
LAYOUT = ParamLayout(n_segments=2, n_dof=2, n_basis=2)
FORBIDDEN = re.compile(r"pickle|marshal|dill|__reduce__|__setstate__|copyreg|shelve", re.IGNORECASE)


def test_no_pickle_marshal_or_dill_in_the_code_that_reads_the_wire_or_the_store() -> None:
    """``grep -rn "pickle\\|marshal\\|dill" placectl services schemas`` finds nothing (nor unpickling hooks)."""
    hits = [
        f"{path.relative_to(ROOT)}:{n}: {line.strip()}"
        for folder in ("placectl", "services", "schemas")
        for path in sorted((ROOT / folder).rglob("*"))
        if path.is_file() and path.suffix in (".py", ".md", ".yaml", ".json", ".toml", ".txt")
        for n, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1)
        if FORBIDDEN.search(line)
    ]
    assert not hits, hits
    assert any((ROOT / "placectl" / "search").glob("checkpoint.py"))  # the scan looked where checkpoints are read


class Result:
    def __init__(self, cost: float, seg: np.ndarray) -> None:
        self.cost, self.segment_costs, self.placed, self.executed = cost, seg, False, True


def evaluate(weights: np.ndarray, goals: np.ndarray) -> list[Result]:
    theta = np.stack([LAYOUT.flatten(weights[i], goals[i]) for i in range(weights.shape[0])])
    cost = ((theta - 0.03) ** 2).sum(axis=1)
    return [Result(float(c), np.array([c / 2, c / 2])) for c in cost]


def checkpoint_of(name: str, iterations: int = 2, key: bytes | None = None) -> bytes:
    theta0 = np.zeros(LAYOUT.size)
    config = LearnConfig(optimizer=name, max_iterations=10, stop_on_placed=False, popsize=6)
    opt = make_optimizer(name, LAYOUT, theta0, seed=2, popsize=6)
    run = LearnRun(LAYOUT, theta0, opt, config, np.random.default_rng(2))
    run.start(evaluate)
    for _ in range(iterations):
        run.step(evaluate)
    return run.to_bytes(key)


def refused(data: bytes, match: str | None = None, key: bytes | None = None) -> str:
    with pytest.raises(CheckpointError, match=match) as err:
        LearnRun.from_bytes(data, key)
    assert "\n" not in str(err.value) and str(err.value)
    return str(err.value)


def forged(data: bytes, change) -> bytes:
    """The checkpoint decoded, changed by ``change(doc)`` and encoded again with a valid digest (no key)."""
    doc = copy.deepcopy(loads(data))
    change(doc)
    return dumps(doc)


@pytest.mark.parametrize("name", ["thesis", "thesis-basic", "pgpe", "cma"])
def test_a_flipped_bit_anywhere_or_a_truncation_is_refused(name: str) -> None:
    data = checkpoint_of(name)
    assert LearnRun.from_bytes(data).iteration == 2
    for at in [*range(HEAD_BYTES + 40), *range(HEAD_BYTES + 40, len(data), max(1, len(data) // 60)), len(data) - 1]:
        flipped = bytearray(data)
        flipped[at] ^= 1 << (at % 8)
        refused(bytes(flipped))
    for size in (0, 3, len(MAGIC), HEAD_BYTES, HEAD_BYTES + 31, HEAD_BYTES + 32, len(data) // 2, len(data) - 1):
        refused(data[:size])
    refused(data + b"\x00", "digest does not match")


def test_another_version_an_unsigned_or_a_wrongly_signed_checkpoint_is_refused() -> None:
    data = checkpoint_of("cma", key=b"secret")
    assert LearnRun.from_bytes(data, b"secret").iteration == 2
    for version in (1, 2, 4, 255):
        refused(data[: len(MAGIC)] + bytes([version]) + data[len(MAGIC) + 1 :], f"format version {version}, this")
    refused(data, "signature does not match", key=b"other")
    refused(checkpoint_of("cma"), "not signed", key=b"secret")
    sig = bytearray(data)
    sig[HEAD_BYTES + 32] ^= 0x80  # in the HMAC
    refused(bytes(sig), "signature does not match", key=b"secret")
    resigned = forged(data, lambda d: None)  # re-encoded by someone without the key: a digest, no HMAC
    refused(resigned, "not signed", key=b"secret")
    assert LearnRun.from_bytes(resigned).iteration == 2  # readable by a learner without a key: that is the limit


def test_forged_fields_of_the_wrong_type_dtype_or_shape_are_refused() -> None:
    data = checkpoint_of("cma")

    def put(path: str, value) -> bytes:
        def change(doc: dict) -> None:
            *parents, last = path.split(".")
            node = doc
            for p in parents:
                node = node[int(p)] if isinstance(node, list) else node[p]
            node[last] = value

        return forged(data, change)

    d = LAYOUT.size
    object_array = {"dtype": "object", "shape": [d], "data": b"\x00" * (8 * d)}
    refused(put("run.theta0", pack_array(np.zeros(d, dtype=np.int64), "int64")), "run.theta0 must be a float64 array")
    refused(put("run.best_theta", object_array), "run.best_theta has dtype 'object'")
    refused(put("run.theta0", {"dtype": "float64", "shape": [d + 1], "data": bytes(8 * d)}), "needs")
    refused(put("run.theta0", pack_array(np.zeros(d + 2))), r"must have shape \(12,\)")
    refused(put("run.theta0", {"dtype": "float64", "shape": [d], "data": bytes(8 * d), "x": 1}), "must be an array")
    refused(put("run.iteration", 2.0), "run.iteration must be an integer")
    refused(put("run.placed", 1), "run.placed must be true or false")
    refused(put("run.best_cost", "0.1"), "run.best_cost must be a float")
    refused(put("run.config.optimizer", "os.system"), "expected one of thesis")
    refused(put("run.surprise", 1), r"run has unknown field\(s\) surprise")
    refused(put("extra", {}), r"checkpoint has unknown field\(s\) extra")
    refused(put("run.rng.state", b"\x01" * 15), "run.rng.state must be 16 bytes")
    refused(put("run.optimizer.popsize", 1), "popsize 1")
    short_mean = ["array", pack_array(np.zeros(5))]
    refused(put("run.optimizer.es..mean", short_mean), r"run.optimizer.es.mean must have shape \(12,\)")
    refused(put("run.optimizer.es..mean", ["array", pack_array(np.zeros(d, np.int64), "int64")]), "float64 array")
    refused(put("run.optimizer.es..mean", ["array", object_array]), "dtype 'object'")
    refused(put("run.optimizer.es..sigma", ["pyobject", "os.system"]), "tag of none, bool")
    refused(put("run.optimizer.es..sigma", ["np.float64", "1.0"]), "tagged np.float64 but holds a str")
    refused(put("run.optimizer.es.opts", {"randn": ["list", []]}), r"unknown field\(s\) opts")
    refused(put("run.optimizer.kind", "CMAEvolutionStrategy"), "expected one of thesis, pgpe, cma")
    deep = ["list", [["list", [["float", 1.0]]]]]
    for _ in range(400):  # nested deeply (msgpack packs up to 511 levels): refused at the second level
        deep = ["list", [deep]]
    refused(put("run.optimizer.es..pop", deep), "none of them a list")

    def drop(doc: dict) -> None:
        del doc["run"]["wall_s"]

    refused(forged(data, drop), "run.wall_s is missing")


def test_msgpack_extension_types_and_non_map_bodies_are_refused() -> None:
    head = MAGIC + bytes([VERSION, 0])
    for body in (msgpack.packb(msgpack.ExtType(1, b"os.system")), msgpack.packb([1, 2]), b"\xc1"):
        with pytest.raises(CheckpointError):
            loads(head + hashlib.sha256(head + body).digest() + body)


def test_an_object_array_cannot_even_be_written() -> None:
    with pytest.raises(TypeError, match="object"):
        pack_array(np.array([object()], dtype=object))
