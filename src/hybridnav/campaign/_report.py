"""Summaries of a campaign store: success rate, time and clearance percentiles, switch statistics,
overall and by varied parameter; and figures of the same."""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hybridnav.campaign._store import read_store

__all__ = ["StoreSummary", "summarize_store", "plot_store", "parameter_columns"]

#: At most this many distinct values are listed one by one; more are binned into quartiles.
MAX_LEVELS = 12


@dataclass(frozen=True)
class StoreSummary:
    """A campaign store summarised.

    Attributes
    ----------
    text : str
        The printed table.
    data : dict
        The same numbers (strict JSON): ``overall`` and ``by`` (parameter -> list of groups).
    """

    text: str
    data: dict[str, Any]


def numeric_column(values: list[Any]) -> np.ndarray:
    return np.array([np.nan if v is None else float(v) for v in values], dtype=float)


def group_statistics(rows: list[dict[str, Any]], has_goal: bool) -> dict[str, Any]:
    n = len(rows)
    done = [r for r in rows if r["status"] == "done"]
    out: dict[str, Any] = {"runs": n, "failed": n - len(done)}
    if has_goal:  # success: the goal reached without any contact on the way
        reached = sum(1 for r in done if r["reached_goal"] == 1 and r["collided"] != 1)
        out["success_rate"] = reached / n if n else None
        out["reached_goal_rate"] = sum(1 for r in done if r["reached_goal"] == 1) / n if n else None
    else:
        out["success_rate"] = None
        out["reached_goal_rate"] = None
    out["collision_rate"] = (sum(1 for r in done if r["collided"] == 1) / n) if n else None
    t_goal = numeric_column([r["t_goal"] for r in done if r["reached_goal"] == 1])
    clear = numeric_column([r["min_clearance"] for r in done])
    clear = clear[np.isfinite(clear)]
    switches = numeric_column([r["switches"] for r in done])
    rate = numeric_column([r["switches_per_second"] for r in done])
    out["t_goal"] = _percentiles(t_goal, (5, 50, 95))
    out["min_clearance"] = {**_percentiles(clear, (5, 50)), "min": float(clear.min()) if clear.size else None}
    out["switches"] = {"mean": float(switches.mean()) if switches.size else None,
                       "p95": float(np.percentile(switches, 95)) if switches.size else None,
                       "max": int(switches.max()) if switches.size else None}
    rate = rate[np.isfinite(rate)]
    out["switches_per_second"] = float(rate.mean()) if rate.size else None
    return out


def _percentiles(values: np.ndarray, qs: tuple[int, ...]) -> dict[str, float | None]:
    values = values[np.isfinite(values)]
    if not values.size:
        return {f"p{q}": None for q in qs}
    return {f"p{q}": float(v) for q, v in zip(qs, np.percentile(values, qs))}


def parameter_columns(meta: dict[str, Any], rows: list[dict[str, Any]]) -> dict[str, list[Any]]:
    """Scalar columns of the varied parameters: numbers as they are, vectors by component
    (``robots[0].start[1]``); values that are neither (obstacle fields) are left out."""
    out: dict[str, list[Any]] = {}
    for key in meta["keys"]:
        values = [r["params"].get(key) for r in rows]
        present = [v for v in values if v is not None]
        if not present:
            continue
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
            out[key] = values
        elif all(isinstance(v, list) and v and all(isinstance(c, (int, float)) for c in v) for v in present) \
                and len({len(v) for v in present}) == 1:
            for k in range(len(present[0])):
                out[f"{key}[{k}]"] = [None if v is None else v[k] for v in values]
        elif all(isinstance(v, (str, bool)) for v in present):
            out[key] = values
    return out


def parameter_groups(values: list[Any]) -> list[tuple[str, np.ndarray]]:
    """``(label, row mask)`` per level, or per quartile bin when there are many numeric levels."""
    levels = sorted({json.dumps(v) for v in values if v is not None})
    if len(levels) <= MAX_LEVELS:
        keys = [json.dumps(v) for v in values]
        return [(_label(json.loads(lv)), np.array([k == lv for k in keys])) for lv in levels]
    x = numeric_column(values)
    edges = np.unique(np.nanpercentile(x, [0, 25, 50, 75, 100]))
    groups = []
    for i in range(len(edges) - 1):
        lo, hi = edges[i], edges[i + 1]
        mask = (x >= lo) & ((x < hi) if i < len(edges) - 2 else (x <= hi))
        groups.append((f"[{lo:.4g}, {hi:.4g}{')' if i < len(edges) - 2 else ']'}", mask))
    return groups


def _label(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.1f}%"


def _f(value: float | None, spec: str = ".3g") -> str:
    return "-" if value is None or (isinstance(value, float) and not math.isfinite(value)) else format(value, spec)


_HEADER = ("runs", "success", "reached goal", "collided", "t_goal p5/p50/p95 (s)", "clearance p5/p50/min (m)",
           "switches mean/p95/max", "switch/s")

#: Printed under the tables: what the columns count.
_LEGEND = ("success: reached the goal without any contact; reached goal: reached it, with or without contact; "
           "collided: touched an obstacle or another robot (min clearance < 0)")


def _row(label: str, s: dict[str, Any]) -> tuple[str, ...]:
    t, c, w = s["t_goal"], s["min_clearance"], s["switches"]
    return (label, str(s["runs"]) + (f" ({s['failed']} failed)" if s["failed"] else ""), _pct(s["success_rate"]),
            _pct(s["reached_goal_rate"]), _pct(s["collision_rate"]), f"{_f(t['p5'])}/{_f(t['p50'])}/{_f(t['p95'])}",
            f"{_f(c['p5'])}/{_f(c['p50'])}/{_f(c['min'])}",
            f"{_f(w['mean'], '.2f')}/{_f(w['p95'], '.3g')}/{_f(w['max'], 'd') if w['max'] is not None else '-'}",
            _f(s["switches_per_second"], ".3g"))


def _table(rows: list[tuple[str, ...]]) -> list[str]:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return ["  ".join(cell.ljust(w) if i == 0 else cell.rjust(w) for i, (cell, w) in enumerate(zip(r, widths))).rstrip()
            for r in rows]


def summarize_store(path: str | Path, *, by: list[str] | None = None) -> StoreSummary:
    """Summarise a store: overall and by each varied parameter (or only those in ``by``).

    Raises
    ------
    ScenarioError
        Not a store, or a ``by`` name that is not a varied parameter.
    """
    from hybridnav.errors import ScenarioError

    meta, rows = read_store(path)
    has_goal = any(r["reached_goal"] is not None for r in rows)
    params = parameter_columns(meta, rows)
    if by:
        unknown = [b for b in by if b not in params]
        if unknown:
            raise ScenarioError(f"--by {unknown[0]!r} is not a varied parameter of this store; "
                                f"known: {', '.join(params) or 'none'}", file=str(path))
        params = {k: params[k] for k in by}
    total = meta["total_runs"]
    counts = {"done": sum(r["status"] == "done" for r in rows), "failed": sum(r["status"] == "failed" for r in rows)}
    lines = [f"campaign {meta['name']!r} ({path}): {len(rows)} of {total} runs stored "
             f"({counts['done']} done, {counts['failed']} failed" + (f", {total - len(rows)} to run)" if len(rows) < total else ")"),
             f"varied: {', '.join(meta['keys'])}", ""]
    data: dict[str, Any] = {"name": meta["name"], "total_runs": total, "stored": len(rows), **counts,
                            "overall": group_statistics(rows, has_goal), "by": {}}
    if not rows:
        return StoreSummary("\n".join(lines + ["no runs stored yet"]), data)
    table = [("", *_HEADER), _row("all runs", data["overall"])]
    lines += _table(table)
    reasons: dict[str, int] = {}
    for r in rows:
        reasons[r["stop_reason"] or r["status"]] = reasons.get(r["stop_reason"] or r["status"], 0) + 1
    lines += ["", _LEGEND, "stop reasons: " + ", ".join(f"{k} {v}" for k, v in sorted(reasons.items()))]
    data["stop_reasons"] = reasons
    for key, values in params.items():
        groups = parameter_groups(values)
        if len(groups) < 2:
            continue
        table = [(f"by {key}", *_HEADER)]
        entries = []
        for label, mask in groups:
            sub = [r for r, m in zip(rows, mask) if m]
            s = group_statistics(sub, has_goal)
            entries.append({"group": label, **s})
            table.append(("  " + label, *_row(label, s)[1:]))
        data["by"][key] = entries
        lines += [""] + _table(table)
    return StoreSummary("\n".join(lines), data)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_")


def plot_store(path: str | Path, out_dir: str | Path, *, fmt: str = "png") -> list[Path]:
    """Figures of a store in ``out_dir`` (see :func:`hybridnav.viz.store_figures`)."""
    from hybridnav.viz import store_figures

    return store_figures(path, out_dir, fmt=fmt)
