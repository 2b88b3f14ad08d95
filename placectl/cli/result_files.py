"""A finished job's result as files: what ``placectl result --out`` writes and ``placectl export`` reads.

The learner's result is a JSON document (services/learner/service.py: ``learned`` and ``initial`` DMP
sequences, ``summary``, ``best_theta``, ``history``); the helpers read it tolerantly (other names for the
same things, a missing history) so that a result of another format still gives what it can.
``placectl learn --out DIR`` writes the same sequences as ``learned.json`` / ``initial.json`` next to a
``result.json`` that holds only the summary: :func:`read_result_file` accepts both layouts.
"""

from __future__ import annotations

import contextlib
import json
import math
from pathlib import Path
from types import SimpleNamespace

from placectl.cli.common import note
from placectl.errors import InputError, NotFoundError
from placectl.schemas.jobs import ProgressEvent

LEARNED_KEYS = ("learned", "learned_dmps", "learned_sequence")
INITIAL_KEYS = ("initial", "initial_dmps", "initial_sequence")
MAX_RESULT_BYTES = 256 * 1024 * 1024


def parse_json(data: bytes | None):
    """The JSON value of ``data``; None for no data or data that is not JSON."""
    if not data:
        return None
    try:
        return json.loads(data)
    except (ValueError, UnicodeDecodeError):
        return None


def first_of(d: dict, *names: str):
    """The value of the first of ``names`` that ``d`` has (and is not None), else None."""
    for name in names:
        if d.get(name) is not None:
            return d[name]
    return None


def write_result(out: Path, reply, parsed, events: list[ProgressEvent]) -> list[str]:
    """result.json (the raw bytes, always when there are any) and summary.json; then what can be made of the
    result: learned.json / initial.json (DMP sequences), trajectory.json (their planned poses), history.json
    and cost.png (the result's history, else the progress events), trajectories.png."""
    out.mkdir(parents=True, exist_ok=True)
    written = []

    def put(name: str, text: str | bytes) -> None:
        (out / name).write_bytes(text if isinstance(text, bytes) else text.encode())
        written.append(name)

    if reply.result:
        put("result.json", reply.result)  # the learner's bytes as they are, whatever their format
    put(
        "summary.json",
        json.dumps(
            {"job_id": reply.job_id, "state": reply.state.value, "summary": reply.summary, "error": reply.error},
            indent=1,
        ),
    )
    d = parsed if isinstance(parsed, dict) else {}
    seqs = {}
    for name, keys in (("learned", LEARNED_KEYS), ("initial", INITIAL_KEYS)):
        value = first_of(d, *keys)
        if value is None:
            continue
        put(f"{name}.json", json.dumps(value, indent=1))
        with contextlib.suppress(Exception):
            seqs[name] = sequence_of(value)
    history = _history(d, events)
    if history:
        put("history.json", json.dumps(history, indent=1))
        if _plot(lambda: _plot_cost(history, out / "cost.png")):
            written.append("cost.png")
    if "learned" in seqs:
        with contextlib.suppress(Exception):
            put("trajectory.json", json.dumps(_trajectories(seqs), indent=1))
        if "initial" in seqs and _plot(lambda: _plot_trajectories(d, seqs, out / "trajectories.png")):
            written.append("trajectories.png")
    return written


def sequence_of(value):
    """A DMP sequence's JSON value as the encoder's DmpSequence (pydantic ValidationError if it is not one)."""
    from placectl.schemas.convert_dmp import sequence_from_model
    from placectl.schemas.dmp import DmpSequenceModel

    return sequence_from_model(DmpSequenceModel.model_validate(value))


def _history(d: dict, events: list[ProgressEvent]) -> list[dict]:
    """Per-iteration costs: the result's own history if it has one, else the progress events'."""
    value = first_of(d, "history", "cost_history")
    if isinstance(value, list) and all(isinstance(h, dict) for h in value):
        return value
    rows = [dict(e.data) for e in events if e.kind == "progress" and "iteration" in e.data and "best_cost" in e.data]
    return rows


def _trajectories(seqs: dict) -> dict:
    from placectl.dmp.plan import Planner

    traj: dict = {}
    for name, seq in seqs.items():
        plan = Planner.for_sequence(seq).plan(with_acc=False)
        traj.setdefault("t_s", plan.t_s.tolist())
        traj.setdefault("dofs", list(seq.dofs))
        traj.setdefault("units", list(seq.units))
        traj[name] = plan.pos[0].tolist()
    return traj


def _plot(fn) -> bool:
    try:
        fn()
        return True
    except Exception as exc:  # noqa: BLE001 - a plot must not lose the result files
        note(f"note: could not plot: {type(exc).__name__}: {exc}")
        return False


def _plot_cost(history: list[dict], path: Path) -> None:
    from placectl.plots import plot_cost_history

    rows = [
        SimpleNamespace(
            iteration=h["iteration"], best_cost=h["best_cost"], current_cost=h.get("current_cost", h["best_cost"])
        )
        for h in history
        if isinstance(h.get("iteration"), int) and isinstance(h.get("best_cost"), (int, float))
    ]
    if not rows:
        raise ValueError("no iteration with a cost in the history")
    plot_cost_history(rows, path)


def _plot_trajectories(d: dict, seqs: dict, path: Path) -> None:
    import numpy as np

    from placectl.dmp.plan import Planner
    from placectl.plots import plot_learned

    n = Planner.for_sequence(seqs["initial"]).plan(with_acc=False).t_s.shape[0]
    demo = first_of(d, "demo_pose", "demo_positions", "demonstration")
    demo_pose = np.asarray(demo, dtype=float) if demo is not None else None
    if demo_pose is None or demo_pose.shape != (n, len(seqs["initial"].dofs)):
        demo_pose = np.full((n, len(seqs["initial"].dofs)), np.nan)  # not in the result: only the DMPs are drawn
    plot_learned(demo_pose, seqs["initial"], seqs["learned"], path)


def read_result_file(path: Path) -> dict:
    """The result document at ``path`` (a result.json, or a directory holding one); when it has no learned
    sequence but a ``learned.json`` lies next to it (``placectl learn --out``), that one is taken in.
    InputError when the file is missing, unreadable, too large or not a JSON object."""
    path = Path(path)
    if path.is_dir():
        path = path / "result.json"
    doc = _read_json(path, "result file")
    if not isinstance(doc, dict):
        raise InputError(f"{path}: not a result document (a JSON object): got {type(doc).__name__}")
    sibling = path.parent / "learned.json"
    if first_of(doc, *LEARNED_KEYS) is None and sibling.is_file():
        doc = {**doc, "learned": _read_json(sibling, "learned sequence")}
    return doc


def _read_json(path: Path, what: str):
    if not path.is_file():
        raise InputError(f"{path}: no such {what}" + (" (is a directory)" if path.is_dir() else ""))
    try:
        size = path.stat().st_size
        if size > MAX_RESULT_BYTES:
            raise InputError(f"{path}: {size} bytes, over the limit of {MAX_RESULT_BYTES} bytes for a {what}")
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror}") from None
    parsed = parse_json(data)
    if parsed is None:
        raise InputError(f"{path}: not a JSON {what}")
    return parsed


def learned_sequence_of(doc: dict, job: str):
    """The document's learned DmpSequence; NotFoundError when it has none, InputError when it is not one."""
    value = first_of(doc, *LEARNED_KEYS)
    if value is None:
        raise NotFoundError(f"{job} has no learned sequence in its result")
    try:
        return sequence_of(value)
    except Exception as exc:  # noqa: BLE001 - pydantic or shape errors: one line
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"{job}: the learned sequence is not a valid DMP sequence: {first}") from None


def summary_of(doc: dict) -> dict:
    """The result's summary (``summary`` or the document itself, as learn --out's result.json is)."""
    summary = doc.get("summary")
    return summary if isinstance(summary, dict) else doc


def finite_or_none(value):
    """A finite number as float, else None (a cost may be missing, null or not a number)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
        return float(value)
    return None
