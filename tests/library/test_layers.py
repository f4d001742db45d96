"""The layers import only downward: solver knows no documents and no web, schemas no service, and the library path
no web framework. Read from the import statements of every module (a lazy import inside a function counts too)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
WEB = ("fastapi", "starlette", "uvicorn", "fastapi_offline", "pydantic_settings")
#: app modules that run without the `server` extra: the library calls, the Client and `graspforce run`
LIBRARY_PATH = ("__init__.py", "services.py", "library.py", "client.py", "limits.py", "problems.py", "encoding.py",
                "cli.py", "datasets.py", "engines.py")


def imported(path: Path, *, module_level: bool = False) -> set[str]:
    """The modules ``path`` imports (only its module-level statements with ``module_level``: what importing it runs)."""
    names = set()
    tree = ast.parse(path.read_text())
    for node in (tree.body if module_level else ast.walk(tree)):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def modules(folder: str) -> list[Path]:
    return sorted(p for p in (ROOT / folder).rglob("*.py") if "node_modules" not in p.parts)


@pytest.mark.parametrize("path", modules("solver"), ids=lambda p: str(p.relative_to(ROOT)))
def test_solver_imports_no_documents_and_no_web(path):
    bad = {name for name in imported(path)
           if name.startswith(("graspforce.schemas", "graspforce.app", "pydantic") + WEB)}
    assert not bad, f"{path.name} imports {sorted(bad)}"


@pytest.mark.parametrize("path", modules("schemas"), ids=lambda p: str(p.relative_to(ROOT)))
def test_schemas_import_no_service_and_no_web(path):
    bad = {name for name in imported(path) if name.startswith(("graspforce.app",) + WEB)}
    assert not bad, f"{path.name} imports {sorted(bad)}"


@pytest.mark.parametrize("name", LIBRARY_PATH)
def test_the_library_path_imports_no_web_framework(name):
    """Importing these loads no web framework (`graspforce serve` imports uvicorn when it runs, and says which extra
    it needs when it is missing)."""
    bad = {m for m in imported(ROOT / "app" / name, module_level=True) if m.startswith(WEB)}
    assert not bad, f"app/{name} imports {sorted(bad)}"


def test_every_import_names_the_installed_namespace():
    """No module imports the repository's folders by their own names (they are not installed as such)."""
    for folder in ("app", "solver", "schemas", "tests", "bench", "graspforce"):
        for path in modules(folder):
            bad = {m for m in imported(path) if m.split(".")[0] in ("app", "solver", "schemas")}
            assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}"
