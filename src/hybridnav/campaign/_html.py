"""The HTML page of ``sweep report``: the summary tables, the figures and a table of the runs that
filters by factor (self-contained: the script and data are inlined)."""

from __future__ import annotations

import html
import json
import re
from pathlib import Path
from typing import Any

from hybridnav.campaign._report import StoreSummary, _safe, parameter_columns, parameter_groups
from hybridnav.campaign._store import read_store

__all__ = ["write_store_page"]

#: runs listed at most in the table (the counts above it always cover every matching run)
MAX_LISTED = 500

_STYLE = ("body{font-family:sans-serif;max-width:1150px;margin:2em auto;padding:0 1em}"
          "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 7px;font-size:90%}"
          "th{background:#f0f0f0}td.num{text-align:right}figure{margin:1em 0}figure img{max-width:100%;"
          "border:1px solid #ddd}figcaption{font-size:90%}.filters label{margin-right:1em;display:inline-block}"
          "#match{font-weight:bold;margin:.5em 0}.failed{background:#fdd}.collided{background:#fee8d0}")

_SCRIPT = r"""
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("runs-data").textContent);
  var selects = Array.prototype.slice.call(document.querySelectorAll(".filters select"));
  var body = document.querySelector("#runs tbody"), match = document.getElementById("match");
  function fmt(v, d) { return v === null || v === undefined ? "-" : (typeof v === "number" ? v.toFixed(d) : String(v)); }
  function median(xs) { if (!xs.length) return null; xs.sort(function (a, b) { return a - b; }); var m = xs.length >> 1;
    return xs.length % 2 ? xs[m] : (xs[m - 1] + xs[m]) / 2; }
  function update() {
    var wanted = selects.map(function (s) { return s.value === "" ? -1 : parseInt(s.value, 10); });
    var rows = data.runs.filter(function (r) {
      for (var k = 0; k < wanted.length; k++) if (wanted[k] >= 0 && r.groups[k] !== wanted[k]) return false;
      return true;
    });
    var done = rows.filter(function (r) { return r.status === "done"; });
    var reached = done.filter(function (r) { return r.reached_goal === 1; });
    var collided = done.filter(function (r) { return r.collided === 1; });
    var tg = median(reached.map(function (r) { return r.t_goal; }));
    match.textContent = rows.length + " of " + data.runs.length + " runs match" +
      (data.has_goal ? ": success " + (rows.length ? (100 * reached.length / rows.length).toFixed(1) : "-") + "%" +
       ", median time to goal " + fmt(tg, 2) + " s" : "") +
      ", collided " + (rows.length ? (100 * collided.length / rows.length).toFixed(1) : "-") + "%" +
      ", failed " + (rows.length - done.length) +
      (rows.length > data.max_listed ? " (the first " + data.max_listed + " are listed)" : "");
    while (body.firstChild) body.removeChild(body.firstChild);
    rows.slice(0, data.max_listed).forEach(function (r) {
      var tr = document.createElement("tr");
      if (r.status !== "done") tr.className = "failed"; else if (r.collided === 1) tr.className = "collided";
      var cells = [r.run_id].concat(r.values, [r.status, r.reached_goal === null ? "-" : (r.reached_goal ? "yes" : "no"),
        fmt(r.t_goal, 2), r.collided ? "yes" : "no", fmt(r.min_clearance, 3), fmt(r.switches, 0), r.stop_reason || "-"]);
      cells.forEach(function (c) { var td = document.createElement("td"); td.textContent = typeof c === "number" ? fmt(c, Number.isInteger(c) ? 0 : 4) : String(c); tr.appendChild(td); });
      body.appendChild(tr);
    });
    document.body.dataset.matching = String(rows.length);
  }
  selects.forEach(function (s) { s.addEventListener("change", update); });
  update();
})();
"""


def _json_for_script(data: Any) -> str:
    return json.dumps(data, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c").replace("&", "\\u0026")


def _finite(value: Any) -> Any:
    return None if isinstance(value, float) and value != value else value


def _label(key: str) -> str:
    """``robots[0].start[1]`` → ``robots[0] start y``: a readable factor name (units follow the field)."""
    match = re.fullmatch(r"(.*)\.start\[([012])\]", key)
    if match:
        return f"{match.group(1)} start {'xyθ'[int(match.group(2))]}"
    return key


def _caption(stem: str, params: dict[str, Any]) -> str:
    """What a ``plot_store`` figure shows, from its file name."""
    if stem == "outcomes":
        return "Distributions over the runs of the time to goal, the minimum clearance and the switches"
    if stem == "starts":
        return "Start positions of the runs, coloured by outcome"
    for key in params:
        if stem == f"by_{_safe(key)}":
            return f"Outcomes by {_label(key)}"
    return stem.replace("_", " ")


def _stats_table(summary: StoreSummary) -> list[str]:
    e = html.escape
    head = ("runs", "failed", "success", "collided", "time to goal p5 / p50 / p95 (s)",
            "min clearance p5 / p50 / min (m)", "switches mean / p95 / max")

    def pct(v: float | None) -> str:
        return "-" if v is None else f"{100 * v:.1f}%"

    def num(v: Any, spec: str = ".3g") -> str:
        return "-" if v is None else format(v, spec)

    def cells(s: dict[str, Any]) -> str:
        t, c, w = s["t_goal"], s["min_clearance"], s["switches"]
        values = (str(s["runs"]), str(s["failed"]), pct(s["success_rate"]), pct(s["collision_rate"]),
                  f"{num(t['p5'])} / {num(t['p50'])} / {num(t['p95'])}",
                  f"{num(c['p5'])} / {num(c['p50'])} / {num(c['min'])}",
                  f"{num(w['mean'], '.2f')} / {num(w['p95'])} / {num(w['max'])}")
        return "".join(f"<td class='num'>{e(v)}</td>" for v in values)

    data = summary.data
    out = ["<h2>Outcomes</h2><table class='summary'><tr><th></th>" + "".join(f"<th>{e(h)}</th>" for h in head) + "</tr>",
           f"<tr><td>all runs</td>{cells(data['overall'])}</tr></table>"]
    for key, groups in data.get("by", {}).items():
        out.append(f"<h3>by {e(_label(key))}</h3><table class='by'><tr><th>{e(_label(key))}</th>"
                   + "".join(f"<th>{e(h)}</th>" for h in head) + "</tr>")
        out += [f"<tr><td>{e(g['group'])}</td>{cells(g)}</tr>" for g in groups]
        out.append("</table>")
    return out


def write_store_page(store: str | Path, out_dir: str | Path, figures: list[Path], summary: StoreSummary) -> Path:
    """Write ``out_dir/index.html`` for the sweep ``store``: ``summary``'s tables, ``figures`` and
    the runs, filterable by each varied parameter (its levels, or quartiles when there are many)."""
    from hybridnav import __version__
    from hybridnav.io import atomic_write

    e = html.escape
    meta, rows = read_store(store)
    out_dir = Path(out_dir)
    params = parameter_columns(meta, rows)
    factors = []
    group_of = [[-1] * len(params) for _ in rows]
    for k, (key, values) in enumerate(params.items()):
        groups = parameter_groups(values)
        factors.append({"key": key, "label": _label(key), "levels": [label for label, _ in groups]})
        for g, (_, mask) in enumerate(groups):
            for i in map(int, mask.nonzero()[0]):
                group_of[i][k] = g
    runs = [{"run_id": r["run_id"], "groups": group_of[i], "values": [_finite(v[i]) for v in params.values()],
             "status": r["status"], "reached_goal": r["reached_goal"], "t_goal": _finite(r["t_goal"]),
             "collided": r["collided"], "min_clearance": _finite(r["min_clearance"]), "switches": r["switches"],
             "stop_reason": r["stop_reason"]} for i, r in enumerate(rows)]
    has_goal = any(r["reached_goal"] is not None for r in rows)
    parts = [
        f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>sweep {e(meta['name'])}</title>",
        f"<style>{_STYLE}</style></head><body><h1>sweep {e(meta['name'])}</h1>",
        f"<p>{len(rows)} of {meta['total_runs']} runs stored in {e(Path(store).name)}; varied: "
        f"{e(', '.join(_label(k) for k in meta['keys']) or 'nothing')}. hybridnav {e(__version__)}.</p>",
        *_stats_table(summary),
        "<h2>Figures</h2>",
    ]
    for n, fig in enumerate(figures, 1):
        rel = fig.relative_to(out_dir) if out_dir in fig.parents else Path(fig.name)
        what = _caption(fig.stem, params)
        parts.append(f"<figure><img src='{e(rel.as_posix())}' alt='{e(what)}'>"
                     f"<figcaption>Figure {n}. {e(what)}.</figcaption></figure>")
    parts.append("<h2>Runs</h2><div class='filters'>")
    for factor in factors:
        options = "".join(f"<option value='{g}'>{e(level)}</option>" for g, level in enumerate(factor["levels"]))
        parts.append(f"<label>{e(factor['label'])} <select data-factor='{e(factor['key'])}'>"
                     f"<option value=''>all</option>{options}</select></label>")
    header = ["run", *(f["label"] for f in factors), "status", "goal", "t_goal (s)", "collided",
              "min clearance (m)", "switches", "stop"]
    parts += ["</div><div id='match'></div>",
              "<table id='runs'><thead><tr>" + "".join(f"<th>{e(h)}</th>" for h in header) + "</tr></thead>"
              "<tbody></tbody></table>",
              "<script type='application/json' id='runs-data'>"
              + _json_for_script({"runs": runs, "factors": factors, "has_goal": has_goal, "max_listed": MAX_LISTED})
              + "</script>",
              f"<script>{_SCRIPT}</script></body></html>"]
    page = out_dir / "index.html"
    with atomic_write(page) as fh:
        fh.write("\n".join(parts))
    return page
