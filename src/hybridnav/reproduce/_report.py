"""Report machinery shared by the per-paper reproduction modules."""

from __future__ import annotations

import html
import importlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hybridnav.io import atomic_write, write_json

__all__ = ["PAPERS", "Row", "PaperResult", "Report", "reproduce_papers", "write_index"]

#: paper id -> (module, title)
PAPERS: dict[str, tuple[str, str]] = {
    "000": ("hybridnav.reproduce.p000", "Azzabi et al. 2014 — limit-cycle reactive navigation, hybrid bounding"),
    "001": ("hybridnav.reproduce.p001", "Benzerrouk et al. ~2009 — tracking + limit cycles, regularized switching"),
    "002": ("hybridnav.reproduce.p002", "Armah et al. 2014 — Corke controllers, Egerstedt GTG/AO/FW navigation"),
    "003": ("hybridnav.reproduce.p003", "Lapierre et al. 2007 — path following + Deformable Virtual Zone"),
    "004": ("hybridnav.reproduce.p004", "Cernega & Solea 2010 — leader-follower formation under a supervisor"),
}


@dataclass(frozen=True)
class Row:
    """One reported-vs-reproduced number.

    ``ok`` is ``True``/``False`` against ``tolerance`` or ``None`` for numbers reported only for
    information (reconstructed setups where the paper's value cannot be matched by design).
    """

    paper: str
    quantity: str
    reported: Any
    reproduced: Any
    tolerance: str = ""
    ok: bool | None = None
    note: str = ""


@dataclass(frozen=True)
class PaperResult:
    paper: str
    title: str
    figures: list[Path] = field(default_factory=list)
    rows: list[Row] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0


@dataclass(frozen=True)
class Report:
    index: Path
    results: list[PaperResult]

    @property
    def rows(self) -> list[Row]:
        return [r for res in self.results for r in res.rows]


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)):
        return "(" + ", ".join(_fmt(v) for v in value) + ")"
    return str(value)


def write_index(out_dir: Path, results: list[PaperResult]) -> Path:
    """``out_dir/index.html``: per paper, the table and the figures."""
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>hybridnav — reproduced seed papers</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
        "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;font-size:90%}"
        ".ok{background:#dfd}.bad{background:#fdd}.info{background:#eef}img{max-width:100%;border:1px solid #ddd;margin:4px 0}"
        "</style></head><body><h1>hybridnav — reproduced seed papers</h1>",
        "<p>Reported numbers are the papers'; reproduced ones come from the bundled scenarios. "
        "Rows marked <i>info</i> compare against reconstructed setups (see notes).</p>",
    ]
    parts.append("<table><tr><th>paper</th><th>figures</th><th>numbers</th><th>within tolerance</th>"
                 "<th>outside</th><th>information only</th><th>time (s)</th></tr>")
    for res in results:
        ok = sum(r.ok is True for r in res.rows)
        bad = sum(r.ok is False for r in res.rows)
        info = sum(r.ok is None for r in res.rows)
        cls = "bad" if bad else ("ok" if res.rows else "info")
        parts.append(f"<tr class='{cls}'><td><a href='#p{res.paper}'>{res.paper}: {html.escape(res.title)}</a></td>"
                     f"<td>{len(res.figures)}</td><td>{len(res.rows)}</td><td>{ok}</td><td>{bad}</td><td>{info}</td>"
                     f"<td>{res.seconds:.1f}</td></tr>")
    parts.append("</table>")
    for res in results:
        parts.append(f"<h2 id='p{res.paper}'>{res.paper}: {html.escape(res.title)}</h2>")
        if res.rows:
            parts.append("<table><tr><th>quantity</th><th>reported</th><th>reproduced</th><th>tolerance</th><th>status</th><th>note</th></tr>")
            for r in res.rows:
                cls, status = ("info", "info") if r.ok is None else (("ok", "ok") if r.ok else ("bad", "outside"))
                parts.append(
                    f"<tr class='{cls}'><td>{html.escape(r.quantity)}</td><td>{html.escape(_fmt(r.reported))}</td>"
                    f"<td>{html.escape(_fmt(r.reproduced))}</td><td>{html.escape(r.tolerance)}</td><td>{status}</td>"
                    f"<td>{html.escape(r.note)}</td></tr>")
            parts.append("</table>")
        for note in res.notes:
            parts.append(f"<p>{html.escape(note)}</p>")
        for fig in res.figures:
            rel = fig.relative_to(out_dir) if fig.is_absolute() and out_dir in fig.parents else fig
            parts.append(f"<div><img src='{html.escape(str(rel))}' alt='{html.escape(fig.stem)}'></div>")
        parts.append(f"<p><small>{res.seconds:.1f} s</small></p>")
    parts.append("</body></html>")
    index = out_dir / "index.html"
    with atomic_write(index) as fh:
        fh.write("\n".join(parts))
    return index


def reproduce_papers(which: str, out_dir: str | Path, *, echo: Callable[[str], None] = print) -> Report:
    """Run the reproduction of ``which`` (a paper id or ``"all"``) into ``out_dir``."""
    out = Path(out_dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    ids = list(PAPERS) if which == "all" else [which]
    results = []
    for pid in ids:
        module_name, title = PAPERS[pid]
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:
                raise
            results.append(PaperResult(pid, title, notes=["not reproduced yet in this version"]))
            echo(f"{pid}: not reproduced yet")
            continue
        start = time.perf_counter()
        paper_dir = out / pid
        paper_dir.mkdir(parents=True, exist_ok=True)
        res = module.reproduce(paper_dir)
        res = PaperResult(res.paper, res.title, res.figures, res.rows, res.notes, time.perf_counter() - start)
        results.append(res)
        n_bad = sum(1 for r in res.rows if r.ok is False)
        echo(f"{pid}: {len(res.figures)} figures, {len(res.rows)} numbers ({n_bad} outside tolerance), {res.seconds:.1f} s")
    write_json(out / "numbers.json", [
        {"paper": r.paper, "quantity": r.quantity, "reported": r.reported, "reproduced": r.reproduced,
         "tolerance": r.tolerance, "ok": r.ok, "note": r.note} for res in results for r in res.rows])
    index = write_index(out, results)
    return Report(index=index, results=results)
