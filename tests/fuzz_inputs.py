"""Structure-aware fuzzing of scenario and sweep files (shared by tests/test_fuzz_inputs.py and
tests/slow/test_fuzz_slow.py).

A case starts from a bundled scenario (or a sweep built on one), applies a few mutations to the
parsed tree (deleting keys, changing types, extreme numbers, deep nesting, long lists, unicode
and control characters, unknown keys), dumps it to YAML and may then mutate the text (alias
bombs, recursive aliases, inserted characters, truncation, tags). The CLI must answer with exit
0 or 2 (3 for a run that cannot go on), never a traceback or an internal error, within a bounded
time and with a short message.
"""

from __future__ import annotations

import copy
import resource
import time
from functools import cache
from pathlib import Path
from typing import Any

import yaml
from click.testing import CliRunner
from hypothesis import event
from hypothesis import strategies as st

from hybridnav.cli import cli

ROOT = Path(__file__).resolve().parents[1]
SCENARIO_FILES = sorted((ROOT / "scenarios").glob("*.yaml"))

#: every answer must fit in this many characters (warnings included)
MAX_OUTPUT_CHARS = 20_000
#: processor seconds one command may use (hostile cases are refused in well under one); measured
#: as CPU time so that a machine shared with other work does not fail the test
MAX_CPU_SECONDS = 60.0
#: the test process may not grow beyond this resident size (kB, as ``ru_maxrss``)
MAX_RSS_KB = 4_000_000
#: a mutated scenario is also run when its steps times robots are at most this
MAX_RUN_ROBOT_STEPS = 3_000
#: simulated time of a run case (s)
RUN_DURATION = 0.3


@cache
def bundled_scenarios() -> tuple[dict[str, Any], ...]:
    return tuple(yaml.safe_load(path.read_text()) for path in SCENARIO_FILES)


def sweep_of(scenario: dict[str, Any]) -> dict[str, Any]:
    """A sweep file on ``scenario``: a grid factor, a random gain-like factor, random starts and
    a random obstacle field."""
    data = copy.deepcopy(scenario)
    data["sim"] = {**data.get("sim", {}), "duration": RUN_DURATION}
    data["sweep"] = {
        "seed": 3,
        "samples": 2,
        "variants": 2,
        "vary": [
            {"path": "sim.dt", "values": [data["sim"].get("dt", 0.01), 2 * data["sim"].get("dt", 0.01)]},
            {"path": "robots[0].start", "box": {"half_widths": [0.05, 0.05, "5 deg"]}},
            {"name": "field", "random_obstacles": {"count": 2, "region": [[-3.0, -3.0], [3.0, 3.0]],
                                                   "size": [0.02, 0.05]}},
        ],
    }
    return data


def _nest(depth: int) -> Any:
    value: Any = 0.5
    for _ in range(depth):
        value = [value]
    return value


EXTREME_VALUES = [
    None, True, False, 0, -1, 1, 2, 2**31, 2**63, 10**40, -(10**40), 1e308, -1e308, 9.2e18, 1e-308, 5e-324,
    -0.0, 0.5, 1e6, float("inf"), float("-inf"), float("nan"), "", " ", "a", "\x00", "nul\x00in", "\x1b[31m",
    "tab\there", "line\nbreak", "\u202eright-to-left", "é", "日本語", "🤖", "$\\frac$", "../../etc/passwd", "90 deg",
    "1e400", "-1e400", "nan", ".inf", "x" * 5000, [], {}, [0], [0, 0], [0, 0, 0], [[0, 0], [1, 0], [0, 1]],
    {"a": 1}, {"circle": {"center": [0, 0], "radius": 1}},
]

values = st.one_of(
    st.sampled_from(EXTREME_VALUES),
    st.integers(min_value=-(10**20), max_value=10**20),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.integers(min_value=1, max_value=300).map(_nest),
    st.integers(min_value=100, max_value=20_000).map(lambda n: [0.25] * n),
)

#: keys a mutation may add (known ones in the wrong place, unknown ones, odd text)
KEYS = ["count", "start_box", "sensors", "period", "radius", "preset", "model", "zeno_switches", "extra", "",
        "x\x00y", "名前", "sweep", "limits", "goal", "seed", "samples", "variants"]


def _nodes(tree: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if isinstance(tree, dict):
        for key, value in tree.items():
            out += _nodes(value, prefix + (key,))
    elif isinstance(tree, list):
        for index, value in enumerate(tree[:50]):
            out += _nodes(value, prefix + (index,))
    return out


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _parent(tree: Any, path: tuple[Any, ...]) -> Any:
    node = tree
    for part in path[:-1]:
        node = node[part]
    return node


def mutate_tree(data: st.DataObject, tree: Any, rounds: int) -> Any:
    """Apply ``rounds`` structure-aware mutations to a copy of ``tree``."""
    tree = copy.deepcopy(tree)
    for _ in range(rounds):
        paths = [p for p in _nodes(tree) if p]
        if not paths:
            break
        path = data.draw(st.sampled_from(paths), label="path")
        parent, last = _parent(tree, path), path[-1]
        kind = data.draw(st.sampled_from(["delete", "replace", "replace", "wrap", "add_key", "duplicate", "perturb",
                                          "perturb"]), label="mutation")
        if kind == "perturb":  # a plausible change: most such files stay valid, so they are run too
            numbers = [p for p in paths if _is_number(_parent(tree, p)[p[-1]])]
            if numbers:
                where = data.draw(st.sampled_from(numbers), label="number")
                holder = _parent(tree, where)
                holder[where[-1]] = holder[where[-1]] * data.draw(st.sampled_from([0.0, 0.5, 0.9, 1.1, 2.0, -1.0, 10.0]),
                                                                  label="factor")
        elif kind == "delete":
            del parent[last]
        elif kind == "replace":
            parent[last] = data.draw(values, label="value")
        elif kind == "wrap":
            parent[last] = data.draw(st.sampled_from([[parent[last]], {"value": parent[last]}, str(parent[last])[:200]]),
                                     label="wrapped")
        elif kind == "add_key":
            target = parent[last] if isinstance(parent[last], dict) else parent
            if isinstance(target, dict):
                target[data.draw(st.sampled_from(KEYS), label="key")] = data.draw(values, label="value")
        elif kind == "duplicate" and isinstance(parent, list):
            parent.extend([copy.deepcopy(parent[last])] * data.draw(st.integers(1, 3000), label="copies"))
    return tree


def _bomb_prefix(levels: int) -> str:
    lines = ['x-bomb:', '  l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"  l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 10)}]" for i in range(1, levels + 1)]
    return "\n".join(lines) + "\n"


def mutate_text(data: st.DataObject, text: str) -> str:
    """Maybe one textual mutation of a dumped YAML document."""
    kind = data.draw(st.sampled_from(["none", "none", "none", "bomb", "recursive", "insert", "truncate", "tag",
                                      "deep", "key"]), label="text mutation")
    lines = text.splitlines(keepends=True)
    at = data.draw(st.integers(0, max(len(lines) - 1, 0)), label="line")
    if kind == "bomb":
        levels = data.draw(st.integers(1, 9), label="levels")
        return _bomb_prefix(levels) + text.replace("name: ", f"description: *l{levels}\nname: ", 1)
    if kind == "recursive":
        return text.replace("name: ", "description: &r [*r]\nname: ", 1)
    if kind == "insert":
        char = data.draw(st.sampled_from(["\x00", "\x07", "\x1b", "\t", "\ufeff", "\u2028", "\ud7ff", "&", "*", "!",
                                          "{", "[", ":", "'", '"', "\\", "%"]), label="char")
        line = lines[at] if lines else ""
        cut = data.draw(st.integers(0, len(line)), label="column")
        lines[at:at + 1] = [line[:cut] + char + line[cut:]]
        return "".join(lines)
    if kind == "truncate":
        return text[: data.draw(st.integers(0, len(text)), label="length")]
    if kind == "tag":
        tag = data.draw(st.sampled_from(["!!python/object/apply:os.system ['true']", "!!python/name:os.system",
                                         "!!binary aGVsbG8=", "!!set {a, b}", "!custom 1", "!!timestamp 2001-12-14"]),
                        label="tag")
        return text.replace("name: ", f"name: {tag}\nx-name: ", 1)
    if kind == "deep":
        depth = data.draw(st.integers(50, 3000), label="depth")
        return text.replace("name: ", f"description: {'[' * depth}{']' * depth}\nname: ", 1)
    if kind == "key":
        key = data.draw(st.sampled_from(["? [1, 2]\n: 3\n", "? {a: 1}\n: 3\n", "1: one\n", "null: x\n", "true: y\n"]),
                        label="key")
        return key + text
    return text


def dump(tree: Any) -> str:
    return yaml.safe_dump(tree, sort_keys=False, allow_unicode=True)


def cap_duration(tree: Any) -> Any:
    """A copy whose ``sim.duration`` is at most :data:`RUN_DURATION` (so a run case is short)."""
    tree = copy.deepcopy(tree)
    if isinstance(tree, dict) and isinstance(tree.get("sim"), dict):
        duration = tree["sim"].get("duration", RUN_DURATION)
        if isinstance(duration, (int, float)) and not isinstance(duration, bool) and duration > RUN_DURATION:
            tree["sim"]["duration"] = RUN_DURATION
        elif "duration" not in tree["sim"]:
            tree["sim"]["duration"] = RUN_DURATION
    return tree


def invoke(args: list[str], allowed: tuple[int, ...], max_chars: int = MAX_OUTPUT_CHARS) -> Any:
    """Run the CLI in-process and check the answer (exit code, no traceback, short, quick)."""
    started, cpu_started = time.perf_counter(), time.process_time()
    result = CliRunner().invoke(cli, args)
    seconds, cpu_seconds = time.perf_counter() - started, time.process_time() - cpu_started
    described = (f"{args}: exit {result.exit_code}, {seconds:.1f} s ({cpu_seconds:.1f} s CPU):\n"
                 f"{result.output[:3000]}")
    assert result.exit_code in allowed, described
    assert "Traceback" not in result.output and "internal error" not in result.output, described
    assert len(result.output) <= max_chars, described
    assert cpu_seconds < MAX_CPU_SECONDS, described
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    assert rss < MAX_RSS_KB, f"{described}\nresident size {rss} kB"
    event(f"{' '.join(a for a in args[:2] if not a.startswith('/'))}: exit {result.exit_code}")
    return result


def check_scenario_case(tmp_path: Path, text: str, run: bool) -> Any:
    """``validate`` the text; when it is valid, small and ``run`` is set, run it too."""
    path = tmp_path / "case.yaml"
    path.write_bytes(text.encode("utf-8", errors="surrogatepass"))
    result = invoke(["validate", str(path)], (0, 2))
    if not run or result.exit_code != 0:
        return result
    from hybridnav.scenario import load_scenario

    scenario = load_scenario(path)
    steps = scenario.spec.sim.duration / scenario.spec.sim.dt
    if steps * len(scenario.robot_names) > MAX_RUN_ROBOT_STEPS:
        return result
    return invoke(["run", str(path), "--out", str(tmp_path / "out")], (0, 3))


def check_sweep_case(tmp_path: Path, text: str, dry_run: bool) -> Any:
    """``validate`` a sweep text, and list its variants when it is valid and ``dry_run`` is set."""
    path = tmp_path / "sweep.yaml"
    path.write_bytes(text.encode("utf-8", errors="surrogatepass"))
    result = invoke(["validate", str(path)], (0, 2))
    if dry_run and result.exit_code == 0:
        invoke(["sweep", "run", str(path), "--dry-run"], (0,), max_chars=400 * 1002)
    return result


def fuzz_scenario(tmp_path: Path, data: st.DataObject, max_rounds: int) -> Any:
    """One case: a bundled scenario mutated ``0..max_rounds`` times (duration capped), validated
    and, when valid and small, run."""
    scenario = data.draw(st.sampled_from(bundled_scenarios()), label="scenario")
    tree = cap_duration(mutate_tree(data, scenario, rounds=data.draw(st.integers(0, max_rounds), label="rounds")))
    return check_scenario_case(tmp_path, mutate_text(data, dump(tree)), run=True)


def fuzz_sweep(tmp_path: Path, data: st.DataObject, max_rounds: int) -> Any:
    """One case: the sweep file of a bundled scenario mutated ``0..max_rounds`` times, checked
    with a dry run."""
    scenario = data.draw(st.sampled_from(bundled_scenarios()), label="scenario")
    tree = mutate_tree(data, sweep_of(scenario), rounds=data.draw(st.integers(0, max_rounds), label="rounds"))
    return check_sweep_case(tmp_path, mutate_text(data, dump(tree)), dry_run=True)
