"""A job's result document (schemas/result.py JobResult) as files: what ``placectl learn --out`` and
``placectl result --out`` write, and what ``placectl export --result`` reads.

    DIR/result.json       the document. ``result --out``: the learner's bytes as they are; ``learn --out``: the
                          document without the two DMP sequences and the history, which lie next to it as
    DIR/learned.json      the learned DMP sequence,
    DIR/initial.json      the sequence the search started from,
    DIR/history.json      the history (``result --out``: the job's progress events if the document has none).

``result --out`` adds summary.json (the gateway's view: job id, state, summary, error), trajectory.json
(the sequences' planned poses) and the plots cost.png and trajectories.png. Both add robustness.png (the
envelope) for a robust job that was validated. :func:`read_result_file` reads either layout back into
one JobResult.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path
from types import SimpleNamespace

from pydantic import ValidationError

from placectl.cli.common import note
from placectl.errors import InputError, NotFoundError
from placectl.schemas.jobs import ProgressEvent
from placectl.schemas.result import RESULT_FILE, HistoryRow, JobResult

MAX_RESULT_BYTES = 256 * 1024 * 1024
PARTS = {"learned": "learned.json", "initial": "initial.json", "history": "history.json"}  # learn --out's own files


def parse_json(data: bytes | None):
    """The JSON value of ``data``; None for no data or data that is not JSON."""
    if not data:
        return None
    try:
        return json.loads(data)
    except (ValueError, UnicodeDecodeError):
        return None


def result_model(value: dict, where: str) -> JobResult:
    """A result document's JSON object as the JobResult; InputError (one line) when it is not one."""
    try:
        return JobResult.model_validate(value)
    except ValidationError as exc:
        first = exc.errors()[0]
        at = ".".join(str(p) for p in first["loc"])
        if first["loc"] and first["loc"][0] in ("learned", "initial"):
            raise InputError(
                f"{where}: the {first['loc'][0]} sequence is not a valid DMP sequence: {at}: {first['msg']}"
            ) from None
        raise InputError(f"{where}: not a result document: {at}: {first['msg']}") from None


def write_result_files(out: Path, doc: JobResult) -> list[str]:
    """``learn --out``'s layout: result.json without the parts, and each part that the document has."""
    out.mkdir(parents=True, exist_ok=True)
    (out / RESULT_FILE).write_text(doc.to_json(exclude=set(PARTS), indent=1))
    return [RESULT_FILE, *_write_parts(out, doc, doc.history)]


def _write_parts(out: Path, doc: JobResult, history: list[HistoryRow]) -> list[str]:
    written = []
    for name in ("learned", "initial"):
        seq = getattr(doc, name)
        if seq is not None:
            (out / PARTS[name]).write_text(seq.model_dump_json(indent=1))
            written.append(PARTS[name])
    if history:
        rows = [row.model_dump(mode="json", exclude_unset=True) for row in history]
        (out / PARTS["history"]).write_text(json.dumps(rows, indent=1))
        written.append(PARTS["history"])
    return written


def write_result(out: Path, reply, events: list[ProgressEvent]) -> list[str]:
    """``result --out``: result.json (the raw bytes, whenever there are any) and summary.json; then what the
    document gives: its sequences and history (else the progress events'), trajectory.json and the plots."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    if reply.result:
        (out / RESULT_FILE).write_bytes(reply.result)  # the learner's bytes as they are
        written.append(RESULT_FILE)
    gateway_view = {"job_id": reply.job_id, "state": reply.state.value, "summary": reply.summary, "error": reply.error}
    (out / "summary.json").write_text(json.dumps(gateway_view, indent=1))
    written.append("summary.json")
    doc = _readable(reply)
    history = doc.history or _event_history(events)
    written += _write_parts(out, doc, history)
    if history and _plot(lambda: _plot_cost(history, out / "cost.png")):
        written.append("cost.png")
    seqs = {}
    for name, seq in (("learned", doc.learned), ("initial", doc.initial)):
        with contextlib.suppress(Exception):  # a sequence whose shapes do not fit: its JSON file is all it gives
            seqs[name] = sequence_of(seq)
    if "learned" in seqs:
        with contextlib.suppress(Exception):
            (out / "trajectory.json").write_text(json.dumps(plan_trajectories(seqs), indent=1))
            written.append("trajectory.json")
        if "initial" in seqs and _plot(lambda: _plot_trajectories(doc, seqs, out / "trajectories.png")):
            written.append("trajectories.png")
    return written + plot_robustness(out, doc)


def plot_robustness(out: Path, doc: JobResult) -> list[str]:
    """robustness.png, the envelope of a validated robust job (placectl.plots.plot_envelope); its name, or []."""
    from placectl.plots import plot_envelope

    r = doc.robustness
    if r is None or not r.envelope or not _plot(lambda: plot_envelope(r, out / "robustness.png")):
        return []
    return ["robustness.png"]


def _readable(reply) -> JobResult:
    """The reply's document, or an empty one (with a note) when its bytes are not a result document."""
    value = parse_json(reply.result)
    if reply.result and not isinstance(value, dict):
        note(f"note: the result of job {reply.job_id} is not a JSON object: kept as result.json only")
        return JobResult()
    try:
        return result_model(value or {}, f"job {reply.job_id}")
    except InputError as err:
        note(f"note: {err}; kept as result.json only")
        return JobResult()


def _event_history(events: list[ProgressEvent]) -> list[HistoryRow]:
    """Per-iteration costs from the job's progress events (rows without a finite cost left out)."""
    rows = []
    for e in events:
        if e.kind == "progress":
            try:
                rows.append(HistoryRow.model_validate(e.data))
            except ValidationError:
                continue
    return rows


def sequence_of(model):
    """A DmpSequenceModel as the core DmpSequence (ValueError if its shapes do not fit together; None: None)."""
    from placectl.schemas.convert_dmp import sequence_from_model

    if model is None:
        raise ValueError("no sequence")
    return sequence_from_model(model)


def plan_trajectories(seqs: dict) -> dict:
    """``{t_s, dofs, units, <name>: [T][D]}``: each named DmpSequence planned on its plan grid (positions)."""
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


def _plot_cost(history: list[HistoryRow], path: Path) -> None:
    from placectl.plots import plot_cost_history

    rows = [
        SimpleNamespace(
            iteration=h.iteration,
            best_cost=h.best_cost,
            current_cost=h.best_cost if h.current_cost is None else h.current_cost,
        )
        for h in history
    ]
    plot_cost_history(rows, path)


def _plot_trajectories(doc: JobResult, seqs: dict, path: Path) -> None:
    import numpy as np

    from placectl.dmp.plan import Planner
    from placectl.plots import plot_learned

    shape = (Planner.for_sequence(seqs["initial"]).plan(with_acc=False).t_s.shape[0], len(seqs["initial"].dofs))
    demo_pose = doc.demo_pose
    if demo_pose is None or demo_pose.shape != shape:
        demo_pose = np.full(shape, np.nan)  # not in the result: only the DMPs are drawn
    plot_learned(demo_pose, seqs["initial"], seqs["learned"], path)


def read_result_file(path: Path) -> JobResult:
    """The result document at ``path`` (a result.json, or a directory holding one), with the parts that
    ``learn --out`` wrote next to it. InputError when a file is missing, unreadable, too large, not JSON or
    not a result document."""
    path = Path(path)
    if path.is_dir():
        path = path / RESULT_FILE
    doc = _read_json(path, "result file")
    if not isinstance(doc, dict):
        raise InputError(f"{path}: not a result document (a JSON object): got {type(doc).__name__}")
    for name, file_name in PARTS.items():
        sibling = path.parent / file_name
        if doc.get(name) is None and sibling.is_file():
            doc = {**doc, name: _read_json(sibling, f"{name} part of a result")}
    return result_model(doc, str(path))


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


def learned_sequence_of(doc: JobResult, job: str):
    """The document's learned DmpSequence; NotFoundError when it has none, InputError when it is not one."""
    if doc.learned is None:
        raise NotFoundError(f"{job} has no learned sequence in its result")
    try:
        return sequence_of(doc.learned)
    except (ValueError, IndexError) as exc:  # shapes that do not fit together: one line
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"{job}: the learned sequence is not a valid DMP sequence: {first}") from None
