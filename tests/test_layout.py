"""The direction of imports (README, "Code layout"): read from the source, so a new import that breaks it fails here.

- the core packages (placectl/dmp, sim, search) and schemas/ import no Zenoh, no transport, no client
  and no service;
- no service imports another service's package;
- the transport and the clients import no service;
- inside the core, imports go search -> sim -> dmp -> ur5: placectl/dmp imports neither placectl/sim nor
  placectl/search, and placectl/ur5 (the UR5's kinematics, below both) nothing of placectl but its errors.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SERVICES = {"encoder", "sim_worker", "learner", "gateway", "web"}
CORE_DIRS = ["placectl/ur5", "placectl/dmp", "placectl/sim", "placectl/search", "schemas"]


def imported_modules(path: Path) -> list[str]:
    """Every module an ``import`` or ``from ... import`` in ``path`` names (at any depth of the file)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module)
    return names


def service_of(module: str) -> str | None:
    """``placectl.<service>...`` -> the service's name; anything else -> None."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "placectl" and parts[1] in SERVICES else None


def sources(folder: str) -> list[Path]:
    files = sorted((REPO / folder).rglob("*.py"))
    assert files, f"no Python files under {folder}"
    return files


@pytest.mark.parametrize("folder", CORE_DIRS)
def test_the_core_and_the_schemas_import_no_zenoh_transport_client_or_service(folder: str) -> None:
    bad = []
    for path in sources(folder):
        for module in imported_modules(path):
            top = module.split(".")
            if (
                top[0] == "zenoh"
                or module.startswith(("placectl.transport", "placectl.clients", "placectl.cli"))
                or service_of(module)
            ):
                bad.append(f"{path.relative_to(REPO)} imports {module}")
    assert bad == []


def bad_imports(folder: str, is_bad) -> list[str]:
    """'<file> imports <module>' for every import in ``folder`` of a module that ``is_bad``."""
    return [
        f"{path.relative_to(REPO)} imports {module}"
        for path in sources(folder)
        for module in imported_modules(path)
        if is_bad(module)
    ]


def imports_upwards(folder: str, module: str) -> bool:
    """placectl/dmp importing sim or search; placectl/ur5 importing any of placectl but itself and errors."""
    if folder == "placectl/ur5":
        return module.startswith("placectl") and not module.startswith(("placectl.ur5", "placectl.errors"))
    return module.startswith(("placectl.sim", "placectl.search"))


@pytest.mark.parametrize("folder", ["placectl/dmp", "placectl/ur5"])
def test_the_core_imports_downwards_only(folder: str) -> None:
    assert bad_imports(folder, lambda module: imports_upwards(folder, module)) == []


@pytest.mark.parametrize("service", sorted(SERVICES))
def test_no_service_imports_another_service(service: str) -> None:
    assert bad_imports(f"services/{service}", lambda module: service_of(module) not in (None, service)) == []


@pytest.mark.parametrize("folder", ["placectl/transport", "placectl/clients"])
def test_the_transport_and_the_clients_import_no_service(folder: str) -> None:
    assert bad_imports(folder, service_of) == []


def test_the_checks_see_a_cross_service_import(tmp_path: Path) -> None:
    """The reader itself: an import of another service is found, at any depth, in either form."""
    path = tmp_path / "m.py"
    path.write_text("def f():\n    from placectl.gateway.store import JobStore\n    import placectl.learner.service\n")
    assert [service_of(m) for m in imported_modules(path)] == ["gateway", "learner"]
