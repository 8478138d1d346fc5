"""The package layers: a module imports another package's public names, never its private
``_modules`` (so each package's ``__init__`` is its whole interface); the campaign package does
not import the command line, and the simulator does not import the figures at import time."""

from __future__ import annotations

import ast
from pathlib import Path

import hybridnav

SRC = Path(hybridnav.__file__).parent


def _imports(path: Path) -> list[tuple[int, str, tuple[str, ...]]]:
    """``(line, module, imported names)`` of every import statement in ``path``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.lineno, node.module, tuple(a.name for a in node.names)))
        elif isinstance(node, ast.Import):
            found.extend((node.lineno, a.name, ()) for a in node.names)
    return found


def _package(path: Path) -> str | None:
    parts = path.relative_to(SRC).parts
    return parts[0] if len(parts) > 1 else None


def test_no_module_imports_another_packages_private_module():
    offences = []
    for path in sorted(SRC.rglob("*.py")):
        own = _package(path)
        for line, module, names in _imports(path):
            parts = module.split(".")
            if parts[0] != "hybridnav" or len(parts) < 2:
                continue
            targets = [parts[1:]] if len(parts) > 2 else [[parts[1], n] for n in names]
            for target in targets:
                if len(target) >= 2 and target[1].startswith("_") and target[0] != own:
                    offences.append(f"{path.relative_to(SRC)}:{line} imports hybridnav.{'.'.join(target)}")
    assert not offences, "\n".join(offences)


def test_campaign_does_not_import_the_cli_and_sim_imports_viz_only_lazily():
    for path in (SRC / "campaign").rglob("*.py"):
        assert not any(m == "hybridnav.cli" or m.startswith("hybridnav.cli.") or m == "click"
                       for _, m, _ in _imports(path)), path
    for path in (SRC / "sim").rglob("*.py"):
        tree = ast.parse(path.read_text())
        top = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
        assert not any(isinstance(n, ast.ImportFrom) and (n.module or "").startswith("hybridnav.viz")
                       for n in top), path
