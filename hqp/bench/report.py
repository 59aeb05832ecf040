"""The benchmark report: machine, versions, tables normalised by the best, the answers, plots."""

from __future__ import annotations

import csv
import datetime
import importlib.metadata
import math
import os
import platform
from collections import defaultdict
from pathlib import Path

import numpy as np

from .metrics import TIME_SHIFT, TOLERANCE, shifted_geometric_mean
from .sets import SETS

PACKAGES = [
    "hqp-control",
    "numpy",
    "scipy",
    "qpsolvers",
    "daqp",
    "quadprog",
    "proxsuite",
    "osqp",
    "clarabel",
    "piqp",
    "highspy",
]


def _f(row: dict, key: str) -> float:
    try:
        return float(row[key])
    except (TypeError, ValueError):
        return math.nan


def _label(row: dict) -> str:
    return row["method"] if row["method"] in ("nsb", "strict") else f"{row['method']}/{row['solver']}"


def machine() -> list[str]:
    """The machine, the day (UTC) and the versions of every package that matters, as Markdown bullets."""
    lines = [
        f"- made: {datetime.datetime.now(datetime.UTC):%Y-%m-%d} (UTC)",
        f"- platform: {platform.platform()}",
        f"- processor: {platform.processor() or platform.machine()}",
        f"- cores: {os.cpu_count()}",
        f"- python: {platform.python_version()}",
    ]
    versions = []
    for pkg in PACKAGES:
        try:
            versions.append(f"{pkg} {importlib.metadata.version(pkg)}")
        except importlib.metadata.PackageNotFoundError:
            continue
    lines.append("- versions: " + ", ".join(versions))
    return lines


def _table(rows: list[dict], preset: str) -> list[str]:
    groups: dict[str, list[dict]] = defaultdict(list)
    for r in rows:
        if r["preset"] in (preset, "n/a"):
            groups[_label(r)].append(r)
    stats = []
    for label, rs in groups.items():
        times = [_f(r, "time_median") for r in rs if not math.isnan(_f(r, "time_median"))]
        stats.append(
            (
                label,
                np.mean([_f(r, "success_rate") for r in rs]),
                shifted_geometric_mean(times, TIME_SHIFT),
                max(_f(r, "max_level_error") for r in rs),
                len(rs),
            )
        )
    ok = [s[2] for s in stats if s[1] >= 0.99 and not math.isnan(s[2])]
    best = min(ok) if ok else min((s[2] for s in stats if not math.isnan(s[2])), default=math.nan)
    out = [
        "| method / back-end | success | time (shifted geo. mean) | × best | worst level error | problems |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for label, succ, t, err, count in sorted(stats, key=lambda s: (-round(s[1], 2), s[2])):
        out.append(f"| {label} | {100 * succ:.0f} % | {1e6 * t:.1f} µs | {t / best:.2f} | {err:.1e} | {count} |")
    return out


def _fastest(rows: list[dict], problem: str, preset: str = "high") -> str:
    cands = [
        r
        for r in rows
        if r["problem"] == problem
        and r["preset"] in (preset, "n/a")
        and r["method"] == "hqp"
        and _f(r, "success_rate") >= 0.99
    ]
    if not cands:
        return "no back-end solved it at the lexicographic optimum"
    cands.sort(key=lambda r: _f(r, "time_median"))
    best = cands[0]
    runner = f", then {cands[1]['solver']} ({1e6 * _f(cands[1], 'time_median'):.0f} µs)" if len(cands) > 1 else ""
    return f"**{best['solver']}** ({1e6 * _f(best, 'time_median'):.0f} µs per hierarchy{runner})"


def _exponent(points: list[tuple[float, float]]) -> float:
    pts = [(x, y) for x, y in points if x > 0 and y > 0 and not math.isnan(y)]
    if len(pts) < 3:
        return math.nan
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def answers(rows: list[dict]) -> list[str]:
    """The questions the report must answer, with numbers from ``rows``."""
    out = ["## Answers", ""]
    missions = sorted({r["problem"] for r in rows if r["set"] == "missions"})
    out.append("Fastest back-end with every hierarchy at the lexicographic optimum (preset high):")
    out.append("")
    paper = {"missions/move_to_goal", "missions/kick_to_goal"}
    for p in missions:
        what = "the paper's 2-variable problems" if p in paper else "2-variable problems of our missions"
        out.append(f"- **{p}** ({what}): {_fastest(rows, p)}.")
    for team in ("teams/N20", "teams/N100"):
        if any(r["problem"] == team for r in rows):
            out.append(f"- **{team}** ({team[7:]} robots): {_fastest(rows, team)}.")
    by: dict[str, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        if r["method"] == "hqp":
            by[r["solver"]][r["preset"]].append(r)
    return out + _default_accuracy(by) + _warm_start(by) + _growth(by)


def _default_accuracy(by: dict[str, dict[str, list[dict]]]) -> list[str]:
    out = [
        "",
        "**Default accuracy against the lexicographic optimum** (preset `default`: each back-end's own "
        "settings; hqp cascade):",
        "",
        "| back-end | success at default | median worst level error | success at high |",
        "| --- | --- | --- | --- |",
    ]
    for solver in sorted(by):
        d, h = by[solver].get("default", []), by[solver].get("high", [])
        if not d:
            continue
        out.append(
            f"| {solver} | {100 * np.mean([_f(r, 'success_rate') for r in d]):.0f} % | "
            f"{np.median([_f(r, 'max_level_error') for r in d]):.1e} | "
            f"{100 * np.mean([_f(r, 'success_rate') for r in h]) if h else math.nan:.0f} % |"
        )
    return out


def _warm_start(by: dict[str, dict[str, list[dict]]]) -> list[str]:
    out = [
        "",
        "**What warm start saves** (a persistent solver over a sequence against a new solver per "
        "hierarchy; missions set, preset high): ",
        "",
        "| back-end | warm [µs/step] | cold [µs/step] | cold / warm |",
        "| --- | --- | --- | --- |",
    ]
    for solver in sorted(by):
        ms = [r for r in by[solver].get("high", []) if r["set"] == "missions"]
        if ms:
            w = np.median([_f(r, "warm_total") for r in ms])
            c = np.median([_f(r, "cold_total") for r in ms])
            out.append(f"| {solver} | {1e6 * w:.0f} | {1e6 * c:.0f} | {c / w:.2f} |")
    return out


def _growth(by: dict[str, dict[str, list[dict]]]) -> list[str]:
    out = [
        "",
        "**How time grows** (random set, preset high; fitted exponent k of time ∝ x^k):",
        "",
        "| back-end | with n | with the number of levels (n = 50) |",
        "| --- | --- | --- |",
    ]
    for solver in sorted(by):
        rs = [r for r in by[solver].get("high", []) if r["set"] == "random"]
        kn = _exponent([(float(r["n"]), _f(r, "time_median")) for r in rs])
        kl = _exponent([(float(r["levels"]), _f(r, "time_median")) for r in rs if r["n"] == "50"])
        if rs:
            out.append(f"| {solver} | {kn:.2f} | {kl:.2f} |")
    return out


def _recovery_share(rows: list[dict]) -> dict[str, dict[str, float]]:
    """Per hqp back-end and set, the share of hierarchies where the back-end missed and recovery answered."""
    share: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        if r["method"] == "hqp" and r["preset"] == "high" and r.get("recovered") not in (None, ""):
            steps = max(int(r["steps"]), 1)
            share[r["solver"]][r["set"]].append(min(_f(r, "recovered"), steps) / steps)
    return {solver: {s: float(np.mean(v)) for s, v in sets.items()} for solver, sets in share.items()}


def recovery_table(rows: list[dict]) -> list[str]:
    """The share of hierarchies each back-end needed recovery on, per set (preset high)."""
    share = _recovery_share(rows)
    if not share:
        return []
    sets = [s for s in SETS if any(s in v for v in share.values())]
    out = [
        "## Recovery: how often the back-end missed",
        "",
        "Share of hierarchies (per problem, averaged over the problems of a set) on which the back-end "
        "missed at least one QP of the cascade — reported infeasible, not found, an iteration limit, or a point "
        "off its constraints — and the cascade's recovery answered instead (preset high; "
        "`Solution.recovered` says what was tried). Every hierarchy of these sets has a solution.",
        "",
        "| back-end | " + " | ".join(f"`{s}`" for s in sets) + " |",
        "| --- | " + " | ".join("---" for _ in sets) + " |",
    ]
    for solver in sorted(share, key=lambda s: share[s].get("feasible", 0.0)):
        cells = [f"{100 * share[solver][s]:.1f} %" if s in share[solver] else "" for s in sets]
        out.append(f"| {solver} | " + " | ".join(cells) + " |")
    return out


def framework_share(rows: list[dict], solver: str = "daqp") -> list[str]:
    """Per set, ``solver``'s time per hierarchy against the time inside its back-end calls (preset high).

    The ratio is what the engine costs around the back-end: building the levels' QPs,
    certifying each answer, holding what it fixed; a shifted geometric mean over the
    problems of the set of (time per hierarchy) / (back-end time per hierarchy).
    """
    out = [
        f"## The framework's share (`hqp` on `{solver}`, preset high)",
        "",
        f"Time per hierarchy over the time spent inside `{solver}`'s own calls, per problem, "
        "and their geometric mean per set: what the engine adds around the back-end (the level QPs, the "
        'certificate of each answer, what a level fixes for the next). "Small cascade": the share of the '
        "hierarchies solved that the small cascade answered (`Solution.cascade`, DAQP only: up to 100 inputs "
        "compiled, up to eight in Python). The compiled cascade calls DAQP's C API, so its back-end time is "
        "DAQP's own work, without the Python wrapper that `daqp.solve` adds to every call.",
        "",
        "| set | problems | time per hierarchy | inside the back-end | time / back-end | small cascade |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    by_set = {}
    for s in SETS:
        cells = [
            r
            for r in rows
            if r["set"] == s
            and r["method"] == "hqp"
            and r["solver"] == solver
            and r["preset"] == "high"
            and _f(r, "solve_median") > 0
            and _f(r, "time_median") > 0
        ]
        if not cells:
            continue
        by_set[s] = cells
        t = np.array([_f(r, "time_median") for r in cells])
        b = np.array([_f(r, "solve_median") for r in cells])
        solved = sum(_f(r, "solved") for r in cells)
        small = f"{100 * sum(_f(r, 'small_cascade') for r in cells) / solved:.0f} %" if solved else "-"
        out.append(
            f"| `{s}` | {len(cells)} | {1e6 * np.median(t):.0f} µs | {1e6 * np.median(b):.0f} µs "
            f"| {_share(cells):.1f} | {small} |"
        )
    if "random" in by_set:  # where the share comes from: by the hierarchies' size
        sizes: dict[int, list[dict]] = defaultdict(list)
        for r in by_set["random"]:
            sizes[int(r["n"])].append(r)
        ns = sorted(sizes)
        out += [
            "",
            "On `random`, by inputs (the same ratios' geometric mean over the hierarchies of each size):",
            "",
            "| inputs | " + " | ".join(str(n) for n in ns) + " |",
            "| --- | " + " | ".join("---" for _ in ns) + " |",
            "| time / back-end | " + " | ".join(f"{_share(sizes[n]):.2f}" for n in ns) + " |",
        ]
    return out if by_set else []


def _share(cells: list[dict]) -> float:
    """The geometric mean over ``cells`` of (time per hierarchy) / (back-end time per hierarchy)."""
    t = np.array([_f(r, "time_median") for r in cells])
    b = np.array([_f(r, "solve_median") for r in cells])
    return float(np.exp(np.mean(np.log(t / b))))


def plots(rows: list[dict], folder: Path) -> list[str]:
    """Time against n per back-end and success per back-end, as PNG files in ``folder``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    made = []
    rs = [r for r in rows if r["set"] == "random" and r["preset"] in ("high", "n/a")]
    if rs:
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for label in sorted({_label(r) for r in rs}):
            pts = defaultdict(list)
            for r in rs:
                if _label(r) == label and not math.isnan(_f(r, "time_median")):
                    pts[int(r["n"])].append(_f(r, "time_median"))
            if pts:
                ns = sorted(pts)
                ax.loglog(ns, [1e3 * np.median(pts[n]) for n in ns], "o-", ms=3, label=label)
        ax.set(xlabel="n (variables)", ylabel="time per hierarchy [ms]", title="random hierarchies, preset high")
        ax.legend(fontsize=6, ncol=2)
        fig.tight_layout()
        fig.savefig(folder / "time_vs_n.png", dpi=100)
        plt.close(fig)
        made.append("time_vs_n.png")
    hs = [r for r in rows if r["preset"] in ("high", "n/a")]
    if hs:
        labels = sorted({_label(r) for r in hs})
        succ = [100 * np.mean([_f(r, "success_rate") for r in hs if _label(r) == lb]) for lb in labels]
        fig, ax = plt.subplots(figsize=(7, 0.3 * len(labels) + 1.5))
        ax.barh(labels, succ)
        ax.set(
            xlabel="success [% of hierarchies at the lexicographic optimum]",
            xlim=(0, 100),
            title="all sets, preset high",
        )
        ax.tick_params(axis="y", labelsize=7)
        fig.tight_layout()
        fig.savefig(folder / "success.png", dpi=100)
        plt.close(fig)
        made.append("success.png")
    share = _recovery_share(rows)
    if share:
        sets = [s for s in SETS if any(s in v for v in share.values())]
        solvers = sorted(share, key=lambda s: share[s].get("feasible", 0.0))
        fig, ax = plt.subplots(figsize=(7, 0.35 * len(solvers) * len(sets) / 2 + 1.8))
        height = 0.8 / len(sets)
        for i, s in enumerate(sets):
            ys = np.arange(len(solvers)) + i * height
            ax.barh(ys, [100 * share[b].get(s, 0.0) for b in solvers], height=height, label=s)
        ax.set_yticks(np.arange(len(solvers)) + 0.4 - height / 2, solvers, fontsize=7)
        ax.set(xlabel="hierarchies on which the back-end missed and recovery answered [%]", title="preset high")
        ax.legend(fontsize=7, title="set", title_fontsize=7)
        fig.tight_layout()
        fig.savefig(folder / "recovery.png", dpi=100)
        plt.close(fig)
        made.append("recovery.png")
    return made


def compare(rows: list[dict], old_path: Path) -> list[str]:
    """The cells whose time changed by more than 1.5x or whose success changed since ``old_path``."""
    old = {(r["problem"], r["method"], r["solver"], r["preset"]): r for r in _read(old_path)}
    out = [
        f"## Compared with {old_path.name}",
        "",
        "| problem | method / back-end | preset | time new / old | success old → new |",
        "| --- | --- | --- | --- | --- |",
    ]
    changes = 0
    for r in rows:
        o = old.get((r["problem"], r["method"], r["solver"], r["preset"]))
        if o is None:
            continue
        ratio = _f(r, "time_median") / _f(o, "time_median") if _f(o, "time_median") else math.nan
        s_old, s_new = _f(o, "success_rate"), _f(r, "success_rate")
        if abs(s_new - s_old) > 1e-9 or not (0.67 < ratio < 1.5):
            changes += 1
            out.append(
                f"| {r['problem']} | {_label(r)} | {r['preset']} | {ratio:.2f} | "
                f"{100 * s_old:.0f} % → {100 * s_new:.0f} % |"
            )
    if not changes:
        out.append("| (no cell changed by more than 1.5× in time or at all in success) | | | | |")
    return out


def _read(path: Path) -> list[dict]:
    with path.open(encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def write_report(results: Path, folder: Path, *, command: str, compare_with: Path | None = None) -> Path:
    """``folder/report.md`` (and its plots) from ``results``."""
    rows = _read(results)
    lines = ["# Solver benchmark on hierarchical control problems", "", f"Made by `{command}`.", "", "## Machine", ""]
    lines += machine()
    lines += [
        "",
        "## Method",
        "",
        "Each cell is a (problem, method, back-end, accuracy preset). Success: every hierarchy of the "
        "problem at its lexicographic optimum — level costs compared in priority order with the "
        f"reference (the cascade on `{'quadprog'}` at high accuracy), relative tolerance per preset "
        f"{TOLERANCE}, and hard constraints within that tolerance. Time: median of repeated solves after a "
        "warm-up, per hierarchy; aggregated by a shifted geometric mean with a shift of "
        f"{1e6 * TIME_SHIFT:.0f} µs (the scale of a control-loop QP), normalised by the fastest method "
        "with full success. A cell that spends more than 30 s checking a sequence stops; the hierarchies it did "
        "not reach count as failed. `nsb` and `weighted` are not lexicographic by design: their success rate "
        "says how often they happen to coincide with the strict optimum (`nsb` and `strict` meet bounds by the "
        "paper's saturation, a scaling, so under binding bounds they are not the constrained optimum either).",
        "",
    ]
    for s in SETS:
        set_rows = [r for r in rows if r["set"] == s]
        if set_rows:
            lines += [f"## Set `{s}` (preset high)", "", *_table(set_rows, "high"), ""]
    lines += [*recovery_table(rows), ""]
    lines += [*framework_share(rows), ""]
    lines += [*answers(rows), ""]
    made = plots(rows, folder)
    for png in made:
        lines += [f"![{png}]({png})", ""]
    if compare_with is not None:
        lines += [*compare(rows, compare_with), ""]
    out = folder / "report.md"
    out.write_text("\n".join(lines), encoding="utf-8")
    return out
