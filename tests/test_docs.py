"""The generated controller reference covers every type; the README links the docs; CI calls test.sh."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_controller_reference_covers_every_type():
    from hybridnav.controllers import CONTROLLERS

    text = (ROOT / "docs" / "controllers.md").read_text()
    missing = [t for t in CONTROLLERS if not t.startswith("test_") and f"## `{t}`" not in text]
    assert not missing, f"docs/controllers.md lacks {missing}: run scripts/controller_docs.py"


def test_readme_links_the_reference_and_sweeps():
    readme = (ROOT / "README.md").read_text()
    assert "docs/controllers.md" in readme and "docs/sweeps.md" in readme
    assert "./run.sh" in readme and "./test.sh" in readme
    assert "test.sh" in (ROOT / ".ci" / "run").read_text()
