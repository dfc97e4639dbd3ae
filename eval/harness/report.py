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

_VERDICT = {True: "consistent", False: "**not consistent**", None: "n/a"}


def _pct(x) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{100 * x:.1f} %"


def _ci(pair, pct=True) -> str:
    lo, hi = pair
    f = _pct if pct else (lambda v: "-inf" if v == -np.inf else "inf" if v == np.inf else f"{v:.2f}")
    return f"[{f(lo)}, {f(hi)}]"


def _binary_md(s) -> list[str]:
    lines = ["| cell | thesis | simulated (95 % Wilson) | Fisher p | Boschloo p | verdict |",
             "|---|---|---|---|---|---|"]
    for c in s["cells"]:
        t = c.get("thesis")
        thesis = f"{t['successes']}/{t['trials']} ({_pct(t['rate'])})" if t else "-"
        lines.append(f"| {c['cell']} | {thesis} | {c['successes']}/{c['n']} = {_pct(c['rate'])} "
                     f"{_ci(c['wilson'])} | {c.get('fisher_p', float('nan')):.3g} | "
                     f"{c.get('boschloo_p', float('nan')):.3g} | {_VERDICT[c.get('consistent')]} |")
    return lines


def _crash_md(s) -> list[str]:
    t = s["thesis"]
    out = [f"Thesis: no crash up to about {t['safe_up_to']} m/s, crashes from {t['crashes_from']} m/s"
           + (f", outlier crash(es) at {t['outliers']} m/s" if t["outliers"] else "") + "."]
    if "v50" in s:
        for key, label in (("v50", "50 %"), ("v10", "10 %")):
            f = s[key]
            note = " (crashes and non-crashes separated: interval is the gap)" if f["separated"] else ""
            out.append(f"Simulated speed at {label} crash probability: {f['speed']:.2f} m/s, "
                       f"profile 95 % {_ci(f['profile'], False)}, delta {_ci(f['delta'], False)}{note}.")
    out += ["", "| speed (m/s) | crashes/n | crash rate (95 % Wilson) |", "|---|---|---|"]
    out += [f"| {c['approach_speed']:.2f} | {c['crashes']}/{c['n']} | {_pct(c['crash_rate'])} "
            f"{_ci(c['wilson'])} |" for c in s["cells"]]
    return out


def _flight_md(s) -> list[str]:
    t = s["thesis"]
    if "ratio" not in s:
        return ["No runs."]
    return ["| | thesis | simulated |", "|---|---|---|",
            f"| flights | {len(t['times'])} | {len(s['times'])} |",
            f"| flight time / possible | {_pct(t['ratio'])} | {_pct(s['ratio'])} {_ci(s['ratio_ci'])} |",
            "", f"Difference simulated - thesis: 95 % bootstrap {_ci(s['difference_ci'])}; "
            f"permutation p = {s['permutation_p']:.3g}."]


def write_report(summaries: list[dict], out_dir, comparisons: list[dict] = (), manifest: dict | None = None,
                 title: str = "Reproduction of the thesis's tests") -> Path:
    """Write ``report.md``, ``summary.json`` and ``figures/*.png`` into ``out_dir``."""
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    figs = make_figures(summaries, out / "figures")
    md = [f"# {title}", ""]
    if manifest:
        md += [f"Episode function `{manifest.get('episode')}`, code `{manifest.get('code_version')}`, "
               f"master seed {manifest.get('master_seed')}.", ""]
    md += ["| protocol | policy | runs | errors | verdict |", "|---|---|---|---|---|"]
    md += [f"| {s['protocol']} | {s['policy']} | {s['runs']} | {s['errors']} | {_VERDICT[s['consistent']]} |"
           for s in summaries]
    for s in summaries:
        md += ["", f"## {s['protocol']} ({s['policy']})", "", s["description"], ""]
        if not s["thesis_policy"]:
            md += ["*Not the policy the thesis ran here: the thesis column is for reference.*", ""]
        md += {"binary": _binary_md, "crash_speed": _crash_md, "flight_time": _flight_md}[s["metric"]](s)
        if s["errors"]:
            md += ["", f"{s['errors']} run(s) ended in an error and are left out of the estimates."]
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
            md.append(f"| {c['protocol']} | {c['a']} | {c['b']} | {c['pairs']} | {_pct(c.get('success_a'))} | "
                      f"{_pct(c.get('success_b'))} | {c.get('only_a', '-')} | {c.get('only_b', '-')} | "
                      f"{c.get('mcnemar_p', float('nan')):.3g} | {tr} | {wp} |")
    path = out / "report.md"
    path.write_text("\n".join(md) + "\n")
    (out / "summary.json").write_text(json.dumps(jsonable({"protocols": summaries, "comparisons": list(comparisons)}),
                                                 indent=1, allow_nan=False))
    return path


def make_figures(summaries: list[dict], fig_dir) -> dict:
    """Draw the figures; returns (protocol, policy) -> figure file name."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig_dir = Path(fig_dir)
    names: dict = {}
    crash = [s for s in summaries if s["metric"] == "crash_speed" and s["cells"]]
    if crash:
        fig, ax = plt.subplots(figsize=(6.5, 4))
        for i, s in enumerate(crash):
            v = np.array([c["approach_speed"] for c in s["cells"]])
            dodge = 0.025 * (i - (len(crash) - 1) / 2)  # keep overlapping error bars apart
            r = np.array([c["crash_rate"] for c in s["cells"]])
            err = np.abs(np.array([c["wilson"] for c in s["cells"]]).T - r)
            line = ax.errorbar(v + dodge, r, yerr=err, fmt="o", capsize=3, label=f"{s['protocol']} ({s['policy']})")
            f = s.get("v50")
            if f and not f["separated"]:
                x = np.linspace(v.min(), v.max(), 200)
                ax.plot(x, 1 / (1 + np.exp(-(f["b0"] + f["b1"] * x))), color=line[0].get_color(), lw=1)
            t = s["thesis"]
            ax.axvspan(t["safe_up_to"], t["crashes_from"], color=line[0].get_color(), alpha=0.08)
        ax.set(xlabel="approach speed (m/s)", ylabel="crash rate",
               title="Crash rate vs approach speed (shaded: thesis onset range)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(fig_dir / "avoid_crash_vs_speed.png", dpi=120)
        plt.close(fig)
        names.update({(s["protocol"], s["policy"]): "avoid_crash_vs_speed.png" for s in crash})
    for s in summaries:
        if s["metric"] == "flight_time" and "times" in s:
            fig, ax = plt.subplots(figsize=(5.5, 3.5))
            bins = np.linspace(0, s["possible"], 13)
            ax.hist(s["times"], bins=bins, density=True, alpha=0.6, label=f"simulated (n={len(s['times'])})")
            ax.hist(s["thesis"]["times"], bins=bins, density=True, histtype="step", lw=2,
                    label=f"thesis (n={len(s['thesis']['times'])})")
            ax.set(xlabel="flight time (s)", ylabel="density", title=f"{s['protocol']}: flight time")
            ax.legend(fontsize=8)
            fig.tight_layout()
            name = f"{s['protocol']}_{s['policy']}_flight_times.png"
            fig.savefig(fig_dir / name, dpi=120)
            plt.close(fig)
            names[(s["protocol"], s["policy"])] = name
        if s["protocol"] == "focus" and s["cells"]:
            fig, ax = plt.subplots(figsize=(5, 3.5))
            rad = np.array([c["params"]["radius"] for c in s["cells"]])
            r = np.array([c["rate"] for c in s["cells"]])
            err = np.abs(np.array([c["wilson"] for c in s["cells"]]).T - r)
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
