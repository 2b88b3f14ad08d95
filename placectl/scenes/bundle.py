"""A scene as it travels: the scene file's text and every file it names, by content digest.

:func:`read_bundle` is the one place that reads a scene from disk: the document (YAML or JSON), then each file it
names (the part's and the fixture's MJCF or meshes) and each file an MJCF names in a ``file=`` attribute (meshes,
textures), relative to the file naming it. Sizes are checked before reading (``max_bytes``, the whole bundle;
``PLACE_MAX_SCENE_BYTES``). A :class:`SceneBundle` holds the bytes under the names as written, so a worker builds
the scene from memory and never opens a path a job names.

The digest is the sha256 of the canonical encoding, ``msgpack.packb([format, document, [[name, bytes] ...
sorted by name]])``: two users with the same files share one compiled scene.
"""

from __future__ import annotations

import hashlib
import posixpath
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from placectl.errors import SceneError, SceneTooLargeError

DEFAULT_MAX_SCENE_BYTES = 16 * 1024 * 1024
FORMATS = {".yaml": "yaml", ".yml": "yaml", ".json": "json"}
MAX_FILES = 256


@dataclass(frozen=True, eq=False)
class SceneBundle:
    """source: the scene file's name as given (for messages); format: yaml or json; document: its bytes;
    files: (name, bytes) pairs sorted by name, the names relative to the scene file's directory (posix)."""

    source: str
    format: str
    document: bytes
    files: tuple[tuple[str, bytes], ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "files", tuple(sorted((str(n), bytes(b)) for n, b in self.files)))

    def canonical(self) -> bytes:
        import msgpack  # not at import: the CLI's --help imports this module and stays light

        return msgpack.packb([self.format, self.document, [list(f) for f in self.files]], use_bin_type=True)

    @property
    def digest(self) -> str:
        return hashlib.sha256(self.canonical()).hexdigest()

    @property
    def size(self) -> int:
        return len(self.document) + sum(len(b) for _, b in self.files)

    def file(self, name: str) -> bytes:
        """The bytes of file ``name``; SceneError if the bundle has none by that name (a bundle that came over
        the wire may lack a file its document names: found by fuzzing, it was a KeyError, ``internal``)."""
        for n, data in self.files:
            if n == name:
                return data
        held = ", ".join(n for n, _ in self.files) or "none"
        raise SceneError([f"scene file {name!r}: not in the scene bundle (its files: {held[:200]})"])

    def __eq__(self, other: object) -> bool:
        return isinstance(other, SceneBundle) and self.canonical() == other.canonical()

    def __hash__(self) -> int:
        return hash(self.digest)


def scene_format(path: str) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise SceneError([f"{path}: a scene file ends in .yaml, .yml or .json, got {suffix or 'no suffix'!r}"])
    return FORMATS[suffix]


def referenced_files(document_names: list[str], read) -> list[str]:
    """Every file a bundle needs: ``document_names`` and, recursively, the ``file=`` attributes of MJCF files.

    read(name) -> bytes. Names are posix paths relative to the scene directory; an MJCF's own references are
    relative to its directory. Returns the names in discovery order, without repeats."""
    names: list[str] = []
    queue = list(document_names)
    while queue:
        name = queue.pop(0)
        if name in names:
            continue
        names.append(name)
        if name.lower().endswith(".xml"):
            queue.extend(_mjcf_references(name, read(name)))
    return names


def _mjcf_references(name: str, data: bytes) -> list[str]:
    try:
        root = ET.fromstring(data)
    except ET.ParseError as err:
        line, col = err.position
        raise SceneError([f"{name}:{line}:{col + 1}: not well-formed XML ({err})"]) from None
    problems = [
        f"{name}: <{el.tag}> is not supported in a scene's MJCF; put the file's content in it"
        for el in root.iter("include")
    ]
    if problems:
        raise SceneError(problems)
    base = posixpath.dirname(name)
    return [posixpath.normpath(posixpath.join(base, el.get("file"))) for el in root.iter() if el.get("file")]


def read_bundle(path: str | Path, max_bytes: int = DEFAULT_MAX_SCENE_BYTES) -> SceneBundle:
    """Read the scene file at ``path`` and the files it names (module docstring). SceneError names each
    missing, oversized or unreadable file; the document's own content is checked by :func:`parse_document`."""
    from placectl.scenes.document import document_files, parse_document  # the document model needs pydantic

    path = Path(path)
    source = str(path)
    fmt = scene_format(source)
    document = _read(path, source, max_bytes)
    names = document_files(parse_document(source, fmt, document))
    root = path.parent
    total = len(document)
    cache: dict[str, bytes] = {}

    def read(name: str) -> bytes:
        nonlocal total
        if name not in cache:
            if posixpath.isabs(name) or Path(name).is_absolute():
                raise SceneError([f"{source}: file {name!r}: expected a path relative to the scene file"])
            cache[name] = _read(root / name, f"{source}: file {name!r}", max_bytes - total)
            total += len(cache[name])
        return cache[name]

    every = referenced_files(names, read)
    if len(every) > MAX_FILES:
        raise SceneError([f"{source}: {len(every)} files referenced, at most {MAX_FILES}"])
    return SceneBundle(source, fmt, document, tuple((n, read(n)) for n in every))


def _read(path: Path, what: str, budget: int) -> bytes:
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise SceneError([f"{what}: no such file ({path})"]) from None
    except OSError as err:
        raise SceneError([f"{what}: cannot be read ({err.strerror})"]) from None
    if not path.is_file():
        raise SceneError([f"{what}: not a regular file ({path})"])
    if size > budget:
        raise SceneTooLargeError(
            [f"{what}: {size} bytes would take the scene over its limit (PLACE_MAX_SCENE_BYTES, {budget} bytes left)"]
        )
    try:
        return path.read_bytes()
    except OSError as err:
        raise SceneError([f"{what}: cannot be read ({err.strerror})"]) from None
