"""The reproduction report: Markdown per protocol plus figures.

Per protocol the thesis's figure stands beside the simulated one with its
interval and a consistency verdict. Figures: crash rate against approach
speed with intervals (like thesis Figure 5.4), flight-time distributions,
focus success against radius.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .analysis import jsonable
from .reference import FULL_NAME

_VERDICT = {True: "consistent", False: "**not consistent**", None: "n/a"}


def _verdict(x: dict) -> str:
    """A summary's or a cell's verdict in words (bold when it is a failure)."""
    v = x.get("verdict")
    if v is None:
        return _VERDICT[x.get("consistent")]
    return f"**{v}**" if v in ("inconsistent", "not measured") else v


def _fallbacks(s: dict) -> str:
    """Fallback steps (runs with any), or "-" when the policy reports none."""
    return "-" if s.get("fallbacks") is None else f"{s['fallbacks']} ({s['fallback_runs']})"


def _p(x) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.3g}"


def _pct(x) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{100 * x:.1f} %"


#: Said instead of an interval of zero width (a bootstrap over runs that are all alike).
ZERO_WIDTH = "(no interval: every run gave the same)"


def _ci(pair, pct=True) -> str:
    """``[lo, hi]``; an interval of zero width is no interval and is said so (:data:`ZERO_WIDTH`)."""
    lo, hi = pair
    if lo is not None and hi is not None and np.isfinite(lo) and lo == hi:
        return ZERO_WIDTH
    f = _pct if pct else (lambda v: "-inf" if v == -np.inf else "inf" if v == np.inf else f"{v:.2f}")
    return f"[{f(lo)}, {f(hi)}]"


def _policy(s: dict, long: bool = False) -> str:
    """The row's policy, with the label it was asked for by when that differs:
    ``avoid (thesis)``, or (``long``) ``avoid, from --policy thesis``."""
    label = s.get("label")
    if not label or label == s["policy"]:
        return s["policy"]
    return f"{s['policy']}, from --policy {label}" if long else f"{s['policy']} ({label})"


def _full(s: dict) -> str:
    """The row's verdict beside the committed full reproduction's."""
    r = s.get("full_reproduction")
    if not r:
        return "-"
    of = " of the Python rows" if r.get("python_twin") else ""
    return (f"same ({r['runs']} runs{of})" if r["matches"]
            else f"**differs**: {r['verdict']} ({r['runs']} runs{of})")


def _quick_md(summaries, manifest) -> list[str]:
    """The quick mode's warning: small cells, little power, with the cell sizes."""
    from .reference import sizes_in_words

    runs = manifest.get("runs_per_cell") or {}
    lines = ["**Quick mode: little power.** Each verdict below rests on small cells "
             f"({runs.get('cell', '?')} runs per cell, {runs.get('speed_step', '?')} per approach-speed step), "
             "so a real difference from the thesis is often missed and a verdict can differ from the full "
             f"reproduction's ({FULL_NAME}: 100 runs per cell, 20 per speed step). Use the quick run to see that "
             "everything works; read the full reproduction for the findings. Cell sizes:", ""]
    lines += [f"- {s['protocol']} ({s['policy']}): {sizes_in_words(s)}" for s in summaries]
    return lines + [""]


def _binary_md(s) -> list[str]:
    lines = ["| cell | thesis | simulated (95 % Wilson) | errors | Fisher p | Boschloo p | verdict |",
             "|---|---|---|---|---|---|---|"]
    for c in s["cells"]:
        t = c.get("thesis")
        thesis = f"{t['successes']}/{t['trials']} ({_pct(t['rate'])})" if t else "-"
        sim = f"{c['successes']}/{c['n']} = {_pct(c['rate'])} {_ci(c['wilson'])}" if c["n"] else "no valid run"
        lines.append(f"| {c['cell']} | {thesis} | {sim} | {c.get('errors', 0)} | {_p(c.get('fisher_p'))} | "
                     f"{_p(c.get('boschloo_p'))} | {_verdict(c)} |")
    return lines


def _speed(x, status, tested, table=False) -> str:
    """A speed, or where it lies outside the tested ones: never a number there."""
    lo, hi = tested
    if status == "below":
        return f"<{lo:.2f}" if table else f"below {lo:.2f}"
    if status == "above":
        return f">{hi:.2f}" if table else f"above {hi:.2f}"
    return "-" if status == "undefined" or x is None else f"{x:.2f}"


def _speed_ci(vals, status, tested) -> str:
    """An interval of speeds; wholly outside the tested speeds in words."""
    lo, hi = tested
    (a, b), (sa, sb) = vals, status
    if "undefined" in status:
        return "undefined"
    def at(x, s, edge):  # an end inside the tested speeds that rounds to an edge
        return s == "within" and f"{x:.2f}" == f"{edge:.2f}"

    if sb == "below" or (sa == "below" and at(b, sb, lo)):
        return f"below {lo:.2f} m/s"
    if sa == "above" or (sb == "above" and at(a, sa, hi)):
        return f"above {hi:.2f} m/s"
    return f"[{_speed(a, sa, tested, True)}, {_speed(b, sb, tested, True)}] m/s"


def _pval(x) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.3g}"


def _crash_md(s) -> list[str]:
    t = s.get("thesis")
    out = []
    if t:
        runs = t.get("runs") or []
        hit = [r[0] for r in runs if r[1]]
        out.append(f"Thesis (Fig. 5.4): no crash up to about {t['safe_up_to']} m/s, crashes from "
                   f"{t['crashes_from']} m/s" + (f", outlier crash(es) at {t['outliers']} m/s" if t["outliers"] else "")
                   + (f"; its {len(runs)} runs: {len(hit)} crashed (at {', '.join(f'{v:.2f}' for v in hit)} m/s)"
                      if runs else "") + ". Thesis speeds are on the thesis's own scale (its speed script assumed "
                   "20 ms per Vicon sample).")
        if t.get("runs_corrected"):
            rc = t["threshold_range_corrected"]
            out.append(f"On the corrected scale (logged Vicon times, docs/thesis-flights.md; {t['corrected_note']}): "
                       f"runs at {', '.join(f'{v:.2f}' for v, _ in t['runs_corrected'])} m/s, onset range "
                       f"{rc[0]:.2f}-{rc[1]:.2f} m/s. The band and thesis-runs tests below use this scale.")
    else:
        out.append("No thesis reference for this protocol.")
    if "pattern" not in s:
        return out + ["", "No valid run: not measured."] + _crash_cells_md(s)
    tested, pat = s["tested_speeds"], s["pattern"]
    level = f"{100 * (1 - s.get('alpha', 0.05)):g} %"
    out += ["", f"Simulated ({sum(c['n'] for c in s['cells'])} runs, {tested[0]:.2f}-{tested[1]:.2f} m/s): "
                f"**{pat['words']}**."]
    drop = pat.get("largest_drop")
    if drop and pat["kind"] != "not monotone":
        out.append(f"The rate falls from {drop[1]}/{drop[2]} at {drop[0]:.2f} m/s to {drop[4]}/{drop[5]} at "
                   f"{drop[3]:.2f} m/s, not significantly (isotonic likelihood-ratio permutation p = "
                   f"{_pval(pat['monotone_p'])}).")
    out.append("")
    if pat["threshold_describes"]:
        for key, label in (("v50", "50 %"), ("v10", "10 %")):
            f = s[key]
            line = (f"- Speed at {label} crash probability: {_speed(f['speed'], f['speed_status'], tested)} m/s; "
                    f"profile {level} {_speed_ci(f['profile'], f['profile_status'], tested)}")
            if f["delta_status"] != ["undefined", "undefined"]:
                line += f", delta {level} {_speed_ci(f['delta'], f['delta_status'], tested)}"
            step = pat["kind"] in ("separated", "quasi-separated")
            out.append(line + (" (outcomes separated by speed: the curve is a step)" if step else "") + ".")
    else:
        out.append(f"- No crash-speed threshold: a logistic curve does not describe these runs ({pat['kind']}).")
    band = s.get("band")
    if band:
        r = band["thesis_range"]
        bt = (f"[{_speed(band['lo'], band['status'][0], tested, True)}, "
              f"{_speed(band['hi'], band['status'][1], tested, True)}] m/s" if pat["threshold_describes"] else "-")
        out.append(f"- Band test (simulated 10 %-50 % band {bt} against the thesis's {r[0]}-{r[1]} m/s): "
                   f"{band['why']}; **{band['verdict']}**.")
    tr = s.get("thesis_runs")
    if tr:
        left = (f"; left out, not extrapolated (outside the tested speeds): "
                f"{', '.join(f'{v:.2f}' for v in tr['left_out'])} m/s" if tr["left_out"] else "")
        out.append(f"- Thesis runs against the simulated crash curve: {len(tr['speeds'])} runs tested{left}; "
                   f"{tr['crashes']} crashed where the curve expects {tr['expected']:.2f}; exact outcome-likelihood "
                   f"p = {_pval(tr['loglik_p'])}, Poisson-binomial crash-count p = {_pval(tr['count_p'])}, "
                   f"Bonferroni p = {_pval(tr['pvalue'])} (smallest attainable {_pval(tr['min_pvalue'])}); "
                   f"**{tr['verdict']}**.")
        t0 = s.get("thesis_runs_thesis_scale")
        if t0:
            out.append(f"  (On the thesis's scale, beside it: {len(t0['speeds'])} runs tested, {t0['crashes']} crashed "
                       f"where the curve expects {t0['expected']:.2f}, Bonferroni p = {_pval(t0['pvalue'])}.)")
    out.append(f"- Verdict: **{s['verdict']}** (inconsistent if either test fails, consistent if one passes "
               f"and neither fails, each at {100 * s.get('alpha', 0.05):g} %).")
    out += _crash_cells_md(s)
    if tr and tr["speeds"]:
        scale = "corrected scale" if tr.get("scale") == "corrected" else "thesis scale"
        out += ["", f"| thesis run speed ({scale}) | outcome | simulated P(crash) |", "|---|---|---|"]
        out += [f"| {v:.2f} | {'crash' if c else 'safe'} | {q:.3f} |"
                for v, c, q in zip(tr["speeds"], tr["crashed"], tr["prob"])]
    return out


def _crash_cells_md(s) -> list[str]:
    out = ["", "| speed (m/s) | crashes/n | crash rate (95 % Wilson) | errors | curve for the thesis-runs test |",
           "|---|---|---|---|---|"]
    for c in s["cells"]:
        sim = (f"{c['crashes']}/{c['n']} | {_pct(c['crash_rate'])} {_ci(c['wilson'])}" if c["n"]
               else "no valid run | -")
        curve = f"{c['curve']:.3f}" if c.get("curve") is not None else "-"
        out.append(f"| {c['approach_speed']:.2f} | {sim} | {c.get('errors', 0)} | {curve} |")
    return out


def _crash_figure(summaries, fig_dir, plt) -> dict:
    """Crash rate against speed per crash-speed protocol (like thesis Fig. 5.4):
    cell rates with Wilson intervals, the logistic curve only where it
    describes the runs, and the thesis's own runs as markers at 0 (safe) and
    1 (crash), on the corrected speed scale where the protocol has one."""
    crash = [s for s in summaries if s["metric"] == "crash_speed" and any(c["n"] for c in s["cells"])]
    names = {}
    for param, (fname, xlabel, title) in _CRASH_FIGURES.items():
        group = [s for s in crash if s.get("speed_param", "approach_speed") == param]
        if group:
            names.update(_crash_axes(group, fig_dir, plt, fname, xlabel, title))
    return names


#: One crash-rate figure per speed axis: the single approaches (like thesis
#: Fig. 5.4) and the chase-speed sweeps.
_CRASH_FIGURES = {
    "approach_speed": ("avoid_crash_vs_speed.png", "approach speed (m/s)",
                       "Crash rate vs approach speed"),
    "pursuer_speed": ("chase_crash_vs_speed.png", "pursuer mean speed (m/s)",
                      "Flights ended early vs the pursuer's speed"),
}


def _crash_axes(crash, fig_dir, plt, fname, xlabel, title) -> dict:
    fig, ax = plt.subplots(figsize=(6.5, 4.8))
    banded = set()
    for i, s in enumerate(crash):
        cells = [c for c in s["cells"] if c["n"]]
        v = np.array([c["approach_speed"] for c in cells])
        dodge = 0.025 * (i - (len(crash) - 1) / 2)  # keep overlapping error bars apart
        r = np.array([c["crash_rate"] for c in cells])
        err = np.abs(np.array([c["wilson"] for c in cells], float).T - r)
        line = ax.errorbar(v + dodge, r, yerr=err, fmt="o", capsize=3,
                           label=f"{s['protocol']} ({s['policy']}): crash rate, 95 % Wilson")
        color = line[0].get_color()
        f, pat = s.get("v50"), s.get("pattern") or {}
        if f and pat.get("kind") == "graded" and f["b1"] is not None and f["b1"] > 0:
            x = np.linspace(v.min(), v.max(), 200)
            ax.plot(x, 1 / (1 + np.exp(-(f["b0"] + f["b1"] * x))), color=color, lw=1,
                    label=f"{s['protocol']} ({s['policy']}): logistic fit")
        t = s.get("thesis")
        if t:
            lo, hi = t.get("threshold_range_corrected") or (t["safe_up_to"], t["crashes_from"])
            scale = "corrected scale" if t.get("threshold_range_corrected") else "thesis scale"
            first = s["protocol"] not in banded  # one band (and one legend entry) per protocol
            banded.add(s["protocol"])
            ax.axvspan(lo, hi, color=color, alpha=0.08 if first else 0.0,
                       label=f"{s['protocol']}: thesis onset range {lo:.2f}-{hi:.2f} m/s ({scale})" if first else None)
            runs = np.array(t.get("runs_corrected") or t.get("runs") or [], float).reshape(-1, 2)
            y = np.where(runs[:, 1] > 0, 1.04 + 0.03 * i, -0.04 - 0.03 * i)
            ax.plot(runs[:, 0], y, "|", ms=9, mew=1.5, color=color)
    if any(s.get("thesis") for s in crash):
        ax.plot([], [], "|", color="gray", label="thesis runs (corrected scale where known): top crash, bottom safe")
    ax.set(xlabel=xlabel, ylabel="crash rate", ylim=(-0.15, 1.15), title=title)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
    fig.tight_layout()
    fig.savefig(Path(fig_dir) / fname, dpi=120, bbox_inches="tight")  # the legend below the axes too
    plt.close(fig)
    return {(s["protocol"], s["policy"]): fname for s in crash}


def _flight_md(s) -> list[str]:
    t = s["thesis"]
    if "ratio" not in s:
        return ["No valid run: not measured."]
    if t is None:
        return ["| | simulated |", "|---|---|", f"| flights | {len(s['times'])} |",
                f"| flight time / possible | {_pct(s['ratio'])} {_ci(s['ratio_ci'])} |",
                "", "No thesis reference for this scenario."]
    md = ["| | thesis | simulated |", "|---|---|---|",
          f"| flights | {len(t['times'])} | {len(s['times'])} |",
          f"| flight time / possible | {_pct(t['ratio'])} | {_pct(s['ratio'])} {_ci(s['ratio_ci'])} |",
          "", f"Difference simulated - thesis: 95 % bootstrap {_ci(s['difference_ci'])}; "
          f"permutation p = {s['permutation_p']:.3g}."]
    if s.get("extra_cells"):
        md += ["", "Cells beyond the thesis (no reference; not pooled into the figure above):", "",
               "| cell | parameters | flights | flight time / possible (95 %) |", "|---|---|---|---|"]
        md += [f"| {c['cell']} | {json.dumps(c['params'])} | {c['n']} | {_pct(c['ratio'])} {_ci(c['ratio_ci'])} |"
               for c in s["extra_cells"]]
    return md


def _code_versions(trees: dict) -> dict:
    """The code versions (git name, exact for dirty trees) that computed the rows, with their row counts."""
    counts: dict = {}
    for t in trees.values():
        for v, n in t["code_versions"].items():
            counts[v] = counts.get(v, 0) + n
    return dict(sorted(counts.items()))


def _trees_md(trees: dict) -> list[str]:
    """Where the rows came from, in one provenance line (:func:`_code_versions`).
    The per (protocol, policy) tree digests are in summary.json (``trees``)."""
    vers = ", ".join(f"`{v}` ({n} rows)" for v, n in _code_versions(trees).items())
    return [f"Provenance: rows computed at {vers}; each protocol and policy's source-tree digest (the code, "
            "scenario, calibration and policy settings its rows depend on; eval/harness/README.md) is in "
            "summary.json's `trees`.", ""]


def _throughput_md(t: dict | None) -> list[str]:
    """The last execution's throughput (``manifest["throughput"]``), per worker."""
    if not t:
        return []
    return [f"Last execution: {t['runs']} runs on {t['executor']} in {t['wall_s']:.1f} s wall, "
            f"{t['workers']} worker(s): {t['runs_per_s_per_worker']:.3g} runs and "
            f"{t['simulated_s_per_s_per_worker']:.3g} simulated seconds per second per worker "
            f"({t['runs_per_s']:.3g} runs/s in all). Timings are the machine's, not the code's.", ""]


def run_times(table) -> dict:
    """``{(protocol, policy): (runs, seconds)}``: each run's wall time (the
    ``wall_time`` column), summed; empty without that column."""
    if table is None or "wall_time" not in table.column_names:
        return {}
    out: dict = {}
    for pid, pol, w in zip(table.column("protocol").to_pylist(), table.column("policy").to_pylist(),
                           table.column("wall_time").to_pylist()):
        n, t = out.get((pid, pol), (0, 0.0))
        out[(pid, pol)] = (n + 1, t + (w or 0.0))
    return out


def _run_times_md(times: dict, workers, order=()) -> list[str]:
    """The time per protocol and policy: its runs' wall times summed, and that
    sum over the workers (what it adds to the sweep's wall time when they all
    run it side by side)."""
    if not times:
        return []
    w = workers or 1
    lines = [f"Run time per protocol (each run's wall time, summed; over {w} worker(s)):", "",
             "| protocol | policy | runs | summed (s) | over the workers (s) |", "|---|---|---|---|---|"]
    keys = [k for k in order if k in times] + [k for k in times if k not in order]
    lines += [f"| {pid} | {pol} | {times[pid, pol][0]} | {times[pid, pol][1]:.1f} | {times[pid, pol][1] / w:.1f} |"
              for pid, pol in keys]
    return lines + [""]


def write_report(summaries: list[dict], out_dir, comparisons: list[dict] = (), manifest: dict | None = None,
                 title: str = "Reproduction of the thesis's tests", trees: dict | None = None,
                 times: dict | None = None) -> Path:
    """Write ``report.md``, ``summary.json`` and ``figures/*.png`` into ``out_dir``.

    ``trees`` (:func:`catchme.eval.harness.store.check_trees` of the rows) names the
    exact source tree of every (protocol, policy); the report takes the code's
    name from the rows, never from the tree that happens to render it.
    ``times`` (:func:`run_times` of the rows): the time per protocol, in the
    report only (timings are the machine's: summary.json stays free of them).
    """
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    figs = make_figures(summaries, out / "figures")
    md = [f"# {title}", ""]
    if manifest:
        md += [f"Episode function `{manifest.get('episode')}`, master seed {manifest.get('master_seed')}.", ""]
        md += _throughput_md(manifest.get("throughput"))
    if times:
        md += _run_times_md(times, ((manifest or {}).get("throughput") or {}).get("workers"),
                            [(x["protocol"], x["policy"]) for x in summaries])
    if trees:
        md += _trees_md(trees)
    if manifest and manifest.get("quick"):
        md += _quick_md(summaries, manifest)
    md += [f"Each verdict is against the thesis; the last column says whether the committed full reproduction "
           f"({FULL_NAME}) came to the same one (\"-\": it has no such row, or this sweep did not run the "
           "simulator).", "",
           "| protocol | policy | runs | errors | fallback steps (runs with any) | verdict | full reproduction |",
           "|---|---|---|---|---|---|---|"]
    md += [f"| {s['protocol']} | {_policy(s)} | {s['runs']} | {s['errors']} | "
           f"{_fallbacks(s)} | {_verdict(s)} | {_full(s)} |" for s in summaries]
    for s in summaries:
        md += ["", f"## {s['protocol']} ({_policy(s, long=True)})", "", s["description"], ""]
        if not s["thesis_policy"]:
            md += ["*Not the policy the thesis ran here: the thesis column is for reference.*", ""]
        md += {"binary": _binary_md, "crash_speed": _crash_md, "flight_time": _flight_md}[s["metric"]](s)
        if s["errors"]:
            md += ["", f"{s['errors']} run(s) ended in an error and are left out of the estimates:", ""]
            md += [f"- {g['runs']} run(s) ({', '.join(g['cells'])}): `{g['message']}`"
                   for g in s.get("error_messages", [])]
        fig = figs.get((s["protocol"], s["policy"]))
        if fig:
            md += ["", f"![{s['protocol']}](figures/{fig})"]
    if comparisons:
        md += ["", "## Paired policy comparisons (same seeds)", "",
               "| protocol | A | B | pairs | success A | success B | only A | only B | McNemar p | time A/B (95 %) | Wilcoxon p |",
               "|---|---|---|---|---|---|---|---|---|---|---|"]
        for c in comparisons:
            ft = "time_ratio" in c
            tr = f"{c['time_ratio']:.3f} {_ci(c['time_ratio_ci'], False)}" if ft else "-"
            wp = f"{c['wilcoxon_p']:.3g}" if ft else "-"
            pairs = f"{c['pairs']}" + (f" ({c['dropped_error_pairs']} left out: an error on either side)"
                                       if c.get("dropped_error_pairs") else "")
            a, b = (_policy({"policy": c[k], "label": c.get(f"label_{k}")}) for k in ("a", "b"))
            md.append(f"| {c['protocol']} | {a} | {b} | {pairs} | {_pct(c.get('success_a'))} | "
                      f"{_pct(c.get('success_b'))} | {c.get('only_a', '-')} | {c.get('only_b', '-')} | "
                      f"{c.get('mcnemar_p', float('nan')):.3g} | {tr} | {wp} |")
    path = out / "report.md"
    path.write_text("\n".join(md) + "\n")
    # The code versions once for the whole file (as the report's provenance
    # line); per (protocol, policy) only the tree digest, which is what differs.
    tree_list = [{"protocol": k[0], "policy": k[1], "tree": v["tree"]} for k, v in (trees or {}).items()]
    (out / "summary.json").write_text(json.dumps(jsonable({"code_versions": _code_versions(trees or {}),
                                                           "protocols": summaries, "comparisons": list(comparisons),
                                                           "trees": tree_list}), indent=1, allow_nan=False))
    return path


def make_figures(summaries: list[dict], fig_dir) -> dict:
    """Draw the figures; returns (protocol, policy) -> figure file name."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig_dir = Path(fig_dir)
    names: dict = {}
    names.update(_crash_figure(summaries, fig_dir, plt))
    for s in summaries:
        if s["metric"] == "flight_time" and "times" in s:
            fig, ax = plt.subplots(figsize=(5.5, 3.5))
            bins = np.linspace(0, s["possible"], 13)
            ax.hist(s["times"], bins=bins, density=True, alpha=0.6, label=f"simulated (n={len(s['times'])})")
            if s["thesis"]:
                ax.hist(s["thesis"]["times"], bins=bins, density=True, histtype="step", lw=2,
                        label=f"thesis (n={len(s['thesis']['times'])})")
            ax.set(xlabel="flight time (s)", ylabel="density", title=f"{s['protocol']}: flight time")
            ax.legend(fontsize=8)
            fig.tight_layout()
            name = f"{s['protocol']}_{s['policy']}_flight_times.png"
            fig.savefig(fig_dir / name, dpi=120)
            plt.close(fig)
            names[(s["protocol"], s["policy"])] = name
        measured = [c for c in s.get("cells", []) if c.get("n")]
        if s["protocol"] == "focus" and measured:
            fig, ax = plt.subplots(figsize=(5, 3.5))
            rad = np.array([c["params"]["radius"] for c in measured])
            r = np.array([c["rate"] for c in measured])
            err = np.abs(np.array([c["wilson"] for c in measured]).T - r)
            ax.errorbar(rad, r, yerr=err, fmt="o", capsize=3, label="simulated (95 % Wilson)")
            th = [c["thesis"] for c in s["cells"] if "thesis" in c]
            ax.plot([c["params"]["radius"] for c in s["cells"] if "thesis" in c], [t["rate"] for t in th],
                    "x", ms=9, label="thesis (n=5)")
            ax.set(xlabel="radius (m)", ylabel="focus kept", ylim=(-0.05, 1.05), title="Focus success vs radius")
            ax.legend(fontsize=8)
            fig.tight_layout()
            name = f"focus_{s['policy']}_vs_radius.png"
            fig.savefig(fig_dir / name, dpi=120)
            plt.close(fig)
            names[("focus", s["policy"])] = name
    return names
