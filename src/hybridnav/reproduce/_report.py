"""Report machinery shared by the per-paper reproduction modules: rows, results and ``index.html``."""

from __future__ import annotations

import datetime
import html
import importlib
import os
import platform
import re
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hybridnav.io import atomic_write, write_json

__all__ = ["PAPERS", "CITATIONS", "MAIN_RUNS", "KINDS", "Row", "PaperResult", "Report", "reproduce_papers",
           "row_status", "write_index", "write_report"]

#: paper id -> (module, title)
PAPERS: dict[str, tuple[str, str]] = {
    "000": ("hybridnav.reproduce.p000", "Azzabi et al. 2014 — limit-cycle reactive navigation, hybrid bounding"),
    "001": ("hybridnav.reproduce.p001", "Benzerrouk et al. ~2009 — tracking + limit cycles, regularized switching"),
    "002": ("hybridnav.reproduce.p002", "Armah et al. 2014 — Corke controllers, Egerstedt GTG/AO/FW navigation"),
    "003": ("hybridnav.reproduce.p003", "Lapierre et al. 2007 — path following + Deformable Virtual Zone"),
    "004": ("hybridnav.reproduce.p004", "Cernega & Solea 2010 — leader-follower formation under a supervisor"),
}

#: paper id -> full citation (authors, title, venue, year)
CITATIONS: dict[str, str] = {
    "000": ("A. Azzabi, M. Regaieg, L. Adouane, O. Nasri, “Hybrid and Multi-controller Architecture for "
            "Autonomous System: Application to the Navigation of a Mobile Robot”, Proceedings of the 11th "
            "International Conference on Informatics in Control, Automation and Robotics (ICINCO), "
            "SciTePress, 2014."),
    "001": ("A. Benzerrouk, L. Adouane, P. Martinet et al., a hybrid architecture coordinating trajectory "
            "tracking and limit-cycle obstacle avoidance by discrete events, with a go-to-goal controller to "
            "regularize the switch back (about 2009; title and venue are not legible in the copy available)."),
    "002": ("S. Armah, S. Yi, T. Abu-Lebdeh, “Implementation of Autonomous Navigation Algorithms on Two-Wheeled "
            "Ground Mobile Robot”, American Journal of Engineering and Applied Sciences 7(1): 149–164, 2014."),
    "003": ("L. Lapierre, R. Zapata, P. Lepinay, “Combined Path-following and Obstacle Avoidance Control of a "
            "Wheeled Robot”, The International Journal of Robotics Research 26(4): 361–375, 2007."),
    "004": ("D. Cernega, R. Solea, “Hybrid Control Structure for Multi-robot Formation”, Artificial Neural "
            "Networks – ICANN 2010, Part II, LNCS 6353, pp. 307–316, Springer, 2010."),
}

#: paper id -> the document of the repository that restates the paper (models, parameters, checks)
DOCS: dict[str, str] = {"000": "docs/seed000_001.md", "001": "docs/seed000_001.md", "002": "docs/seed002.md",
                        "003": "docs/seed003.md", "004": "docs/seed004.md"}

#: paper id -> (bundled scenario of its main run, what it is): played back in the report
MAIN_RUNS: dict[str, tuple[str, str]] = {
    "000": ("000-reactive-limit-cycle", "attraction and limit-cycle avoidance of one obstacle (d_detect = 1 m)"),
    "001": ("001-tracking-regularized", "trajectory tracking with the regularized switch back (paper Figs. 16–18)"),
    "002": ("002-navigation", "GTG / AO / follow-wall navigation, sim.I.am set-up (paper Fig. 25a)"),
    "003": ("003-obstacle-on-path", "path following around a circle on the path"),
    "004": ("004-case-1", "case I: circle leader, follower at psi_d = 135° (paper Fig. 6)"),
}

#: (paper, figure file stem) -> (what it shows, the paper's figure or "" when it has none)
FIGURE_CAPTIONS: dict[tuple[str, str], tuple[str, str]] = {
    ("000", "paths"): ("Paths with the obstacle, its circle of influence R_I (the limit cycle), the target and "
                       "the switch points, for the two detection settings", ""),
    ("000", "switch_moments"): ("Mode over time (attraction / avoidance): the switch moments", ""),
    ("000", "lyapunov"): ("Lyapunov function of the active mode (V1 = d²/2, V2 = θe²/2), switch-ins marked", ""),
    ("000", "fig6_8_envelopes"): ("Guaranteed envelopes of x, y and θ over the verification horizon, with "
                                  "sampled solutions from the initial box", "Figs. 6–8"),
    ("000", "fig_tube"): ("Reachable tube of the robot centre with sampled paths", "Figs. 6–8"),
    ("001", "paths"): ("Paths of the hard and the regularized switching, switch points marked", "Figs. 13 and 16"),
    ("001", "switch_moments"): ("Mode over time for both switching schemes", "Figs. 14 and 17"),
    ("001", "lyapunov_tt"): ("V_TT over time, its values at the switch-ins marked", "Figs. 15 and 18"),
    ("002", "move_to_point"): ("Move to a point: path from (5, 9, π)", "Fig. 21"),
    ("002", "move_to_pose"): ("Move to a pose: path, driving in reverse", "Fig. 22"),
    ("002", "follow_line"): ("Follow a line: path", "Fig. 23"),
    ("002", "follow_circle"): ("Follow a circle: path", "Fig. 24"),
    ("002", "navigation"): ("Navigation with the sim.I.am Khepera III: path around the block", "Fig. 25a"),
    ("002", "navigation_modes"): ("Navigation: mode over time", ""),
    ("002", "navigation_x80sv"): ("Navigation with the Dr Robot X80SV set-up: path", "Fig. 25b"),
    ("002", "u-trap"): ("Navigation out of a U-shaped trap (the project's scene)", ""),
    ("002", "corridor"): ("Navigation along an L-shaped corridor (the project's scene)", ""),
    ("002", "office"): ("Navigation across an office floor (the project's scene)", ""),
    ("002", "reachability"): ("Navigation: guaranteed enclosure of every path from a small box around the start "
                              "(go-to-goal, 1.5 s), with simulated paths", ""),
    ("003", "paths_and_zones"): ("Paths of every scene with the obstacles and the deformable virtual zone", ""),
    ("003", "forward_speed"): ("Forward speed u over time", "Fig. 7"),
    ("003", "target_abscissa"): ("Abscissa s(t) of the virtual target; in the U-trap it runs back", "Table 1(d)"),
    ("003", "lyapunov"): ("Lyapunov functions: non-increasing while the zone is free, raised by the avoidance", ""),
    ("004", "fig6_paths"): ("Leader and follower paths, cases I and II", "Fig. 6"),
    ("004", "fig7_sliding_surfaces"): ("Sliding surfaces s1 and s2 over time", "Fig. 7"),
    ("004", "fig8_distance_error"): ("Distance error d_d − d over time", "Fig. 8"),
    ("004", "fig9_bearing_error"): ("Bearing error ψ_d − ψ over time", "Fig. 9"),
    ("004", "004-convoy-5"): ("A convoy of five behind a circle leader: paths and distance errors (extension)", ""),
    ("004", "004-wedge-4"): ("A wedge of four: paths and distance errors (extension)", ""),
    ("004", "supervisor_states"): ("Obstacles entering the sensitivity sphere: paths and the follower "
                                   "supervisor's rest state after each cycle (extension)", ""),
}

#: kinds of reference value: a number printed in the paper, a target of the reconstruction (a value
#: derived from the paper's set-up or theory, or an acceptance check), or the project's extension
KINDS = ("paper", "target", "extension")


@dataclass(frozen=True)
class Row:
    """One reference-vs-reproduced number.

    ``ok`` is ``True``/``False`` against ``tolerance`` or ``None`` for numbers reported only for
    information (reconstructed setups where the reference cannot be matched by design). ``kind``
    says where ``reported`` comes from (one of :data:`KINDS`): ``"paper"`` only for numbers printed
    in the paper.
    """

    paper: str
    quantity: str
    reported: Any
    reproduced: Any
    tolerance: str = ""
    ok: bool | None = None
    note: str = ""
    kind: str = "target"

    def __post_init__(self) -> None:
        if self.ok is not None:
            object.__setattr__(self, "ok", bool(self.ok))  # NumPy booleans are not ``True``
        if self.kind not in KINDS:
            raise ValueError(f"Row.kind must be one of {KINDS}, got {self.kind!r}")


@dataclass(frozen=True)
class PaperResult:
    paper: str
    title: str
    figures: list[Path] = field(default_factory=list)
    rows: list[Row] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0
    viewer: dict[str, Any] | None = None


@dataclass(frozen=True)
class Report:
    index: Path
    results: list[PaperResult]

    @property
    def rows(self) -> list[Row]:
        return [r for res in self.results for r in res.rows]


def row_status(ok: bool | None) -> str:
    """``"within"``, ``"outside"`` or ``"info"``: the one classification used everywhere."""
    return "info" if ok is None else ("within" if ok else "outside")


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)):
        return "(" + ", ".join(_fmt(v) for v in value) + ")"
    return str(value)




def _git_commit() -> str | None:
    """The checkout's commit (with ``+changes`` when the work tree differs), if installed from one."""
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=here, capture_output=True,
                                text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=5, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return commit + (" +changes" if dirty else "") if commit else None


def run_context(command: str | None = None) -> dict[str, Any]:
    """Date, version, commit, command line and machine of a report."""
    from hybridnav import __version__

    return {
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "hybridnav": __version__,
        "commit": _git_commit(),
        "command": command if command is not None else "hybridnav.reproduce.reproduce_papers (Python)",
        "machine": f"{platform.system()} {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
    }


_STYLE = ("body{font-family:sans-serif;max-width:1150px;margin:2em auto;padding:0 1em;line-height:1.4}"
          "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;font-size:90%;"
          "vertical-align:top}th{background:#f0f0f0}.within{background:#dfd}.outside{background:#fdd}"
          ".info{background:#eef}figure{margin:1em 0}figure img{max-width:100%;border:1px solid #ddd}"
          "figcaption{font-size:90%;color:#333}.meta td{border:none;padding:1px 8px}.cite{font-size:95%}"
          ".kind{color:#666;font-size:85%}.time{color:#555}")


def _counts(rows: list[Row]) -> dict[str, int]:
    counts = {"within": 0, "outside": 0, "info": 0}
    for r in rows:
        counts[row_status(r.ok)] += 1
    return counts


def write_index(out_dir: Path, results: list[PaperResult], context: dict[str, Any] | None = None) -> Path:
    """``out_dir/index.html``: the run's context, an overview, then per paper its citation, table,
    figures (numbered, captioned) and the player of its main run."""
    from hybridnav.viz import viewer_assets, viewer_element

    e = html.escape
    context = context if context is not None else run_context()
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'><title>hybridnav — reproduced seed papers</title>",
        f"<style>{_STYLE}</style>",
        viewer_assets() if any(res.viewer for res in results) else "",
        "</head><body><h1>hybridnav — reproduced seed papers</h1>",
        "<table class='meta'>",
        *(f"<tr><td>{e(label)}</td><td>{e(str(context.get(key) or 'not available'))}</td></tr>"
          for key, label in (("date", "date"), ("hybridnav", "hybridnav version"), ("commit", "git commit"),
                             ("command", "command"), ("machine", "machine"))),
        "</table>",
        "<p>Each paper's experiments are run from the bundled scenarios. In the tables, the <b>paper</b> column "
        "holds only numbers printed in the paper; the <b>target / extension</b> column holds values the "
        "reconstruction is checked against (derived from the paper's set-up or theory, or an acceptance check) "
        "and the references of the project's own extensions. Rows marked <i>info</i> are compared for "
        "information only (a reconstructed set-up cannot match by design; see the notes). Notes refer to the "
        "documents of the repository (docs/seedNNN.md) that restate each paper.</p>",
        "<h2>Overview</h2>",
        "<table class='overview'><tr><th>paper</th><th>figures</th><th>numbers</th><th>within tolerance</th>"
        "<th>outside tolerance</th><th>information only</th><th>time to reproduce (s)</th></tr>",
    ]
    for res in results:
        c = _counts(res.rows)
        cls = "outside" if c["outside"] else ("within" if res.rows else "info")
        parts.append(f"<tr class='{cls}' data-paper='{e(res.paper)}'><td><a href='#p{e(res.paper)}'>{e(res.paper)}: "
                     f"{e(res.title)}</a></td><td>{len(res.figures)}</td><td class='n-numbers'>{len(res.rows)}</td>"
                     f"<td class='n-within'>{c['within']}</td><td class='n-outside'>{c['outside']}</td>"
                     f"<td class='n-info'>{c['info']}</td><td>{res.seconds:.1f}</td></tr>")
    parts.append("</table>")
    figure_no = 0
    for res in results:
        pid = e(res.paper)
        parts.append(f"<h2 id='p{pid}'>{pid}: {e(res.title)}</h2>")
        if res.paper in CITATIONS:
            parts.append(f"<p class='cite'>{e(CITATIONS[res.paper])} Restated in {e(DOCS[res.paper])}.</p>")
        parts.append(f"<p class='time'>Time to reproduce this paper: {res.seconds:.1f} s (wall clock).</p>")
        if res.rows:
            parts.append("<table class='numbers'><tr><th>quantity</th><th>paper</th><th>target / extension</th>"
                         "<th>reproduced</th><th>tolerance</th><th>status</th><th>note</th></tr>")
            for r in res.rows:
                status = row_status(r.ok)
                ref = e(_fmt(r.reported))
                paper_cell, other_cell = (ref, "") if r.kind == "paper" else ("", f"{ref} <span class='kind'>({r.kind})</span>")
                parts.append(
                    f"<tr class='{status}'><td>{e(r.quantity)}</td><td>{paper_cell}</td><td>{other_cell}</td>"
                    f"<td>{e(_fmt(r.reproduced))}</td><td>{e(r.tolerance)}</td><td>{status}</td>"
                    f"<td>{e(r.note)}</td></tr>")
            parts.append("</table>")
        for note in res.notes:
            parts.append(f"<p>{e(note)}</p>")
        for fig in res.figures:
            figure_no += 1
            rel = fig.relative_to(out_dir) if fig.is_absolute() and out_dir in fig.parents else fig
            what, paper_fig = FIGURE_CAPTIONS.get((res.paper, fig.stem), (fig.stem.replace("_", " "), ""))
            corresponds = f" Corresponds to the paper's {paper_fig}." if paper_fig else " No counterpart in the paper."
            caption = f"Figure {figure_no}. {what}.{corresponds}"
            parts.append(f"<figure><img src='{e(rel.as_posix())}' alt='{e(what)}'>"
                         f"<figcaption>{e(caption)}</figcaption></figure>")
        if res.viewer is not None:
            scenario, what = MAIN_RUNS.get(res.paper, (res.viewer.get("scenario", ""), ""))
            parts.append(f"<h3>Main run, played back: {e(scenario)}</h3><p>{e(what)}. Its trace, events.csv and "
                         f"summary.json are in {e(res.paper)}/main-run/.</p>")
            parts.append(viewer_element(res.viewer))
            if res.viewer.get("animation"):
                figure_no += 1
                caption = (f"Figure {figure_no}. The main run ({scenario}) animated: bodies with headings, trails, "
                           "sensor rays, modes as colours, time.")
                parts.append(f"<figure><img src='{e(res.viewer['animation'])}' alt='{e(caption)}'>"
                             f"<figcaption>{e(caption)}</figcaption></figure>")
    parts.append("</body></html>")
    index = out_dir / "index.html"
    with atomic_write(index) as fh:
        fh.write("\n".join(parts))
    return index


def write_report(out_dir: Path, results: list[PaperResult], context: dict[str, Any] | None = None) -> Path:
    """``numbers.json`` (every row) and ``index.html`` in ``out_dir``; returns the index."""
    write_json(out_dir / "numbers.json", [
        {"paper": r.paper, "quantity": r.quantity, "reported": r.reported, "kind": r.kind,
         "reproduced": r.reproduced, "tolerance": r.tolerance, "ok": r.ok, "status": row_status(r.ok),
         "note": r.note} for res in results for r in res.rows])
    return write_index(out_dir, results, context)


def main_run_viewer(paper: str, paper_dir: Path) -> dict[str, Any] | None:
    """Simulate the paper's main run into ``paper_dir/main-run`` and return its viewer payload."""
    if paper not in MAIN_RUNS:
        return None
    from hybridnav.data import scenario_path
    from hybridnav.io import write_run_outputs
    from hybridnav.scenario import load_scenario
    from hybridnav.sim import simulate
    from hybridnav.viz import read_run_data, viewer_payload

    name, what = MAIN_RUNS[paper]
    scenario = load_scenario(scenario_path(name))
    run_dir = paper_dir / "main-run"
    trace = simulate(scenario)
    write_run_outputs(trace, run_dir)
    payload = viewer_payload(read_run_data(run_dir), scenario, title=f"{name}: {what}")
    payload["animation"] = _main_run_animation(run_dir, float(trace.t[-1]))
    return payload


#: The main runs' animations: at most this many seconds of video, at 10 frames/s, 480 px wide.
ANIMATION_SECONDS = 15.0


def _main_run_animation(run_dir: Path, duration: float) -> str | None:
    """``run_dir/animation.gif`` of the main run (sped up to at most :data:`ANIMATION_SECONDS`);
    its path relative to the report, or None when it cannot be drawn (no Pillow)."""
    from hybridnav.errors import DependencyNotInstalled
    from hybridnav.viz import animate_run_dir

    try:
        out = animate_run_dir(run_dir, run_dir / "animation.gif", speed=max(1.0, duration / ANIMATION_SECONDS),
                              fps=10.0, width=480)
    except DependencyNotInstalled:
        return None
    return f"{run_dir.parent.name}/{run_dir.name}/{out.name}"


def reproduce_papers(which: str, out_dir: str | Path, *, echo: Callable[[str], None] = print,
                     command: str | None = None) -> Report:
    """Run the reproduction of ``which`` (a paper id or ``"all"``) into ``out_dir``: per paper its
    figures and data in ``out_dir/NNN/`` (its main run in ``NNN/main-run/``), then ``numbers.json``
    and ``index.html``. ``command`` is the command line shown at the top of the report."""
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
        viewer = main_run_viewer(pid, paper_dir)
        res = PaperResult(res.paper, res.title, res.figures, res.rows, res.notes, time.perf_counter() - start, viewer)
        results.append(res)
        n_bad = sum(1 for r in res.rows if r.ok is False)
        echo(f"{pid}: {len(res.figures)} figures, {len(res.rows)} numbers ({n_bad} outside tolerance), {res.seconds:.1f} s")
    index = write_report(out, results, run_context(command))
    return Report(index=index, results=results)
