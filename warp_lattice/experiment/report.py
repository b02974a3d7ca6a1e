"""``report.md``: what ran, the thesis's statements beside this reproduction's numbers, the figures."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from warp_lattice.experiment import statements as st
from warp_lattice.experiment.counts import THESIS_COUNTS, THESIS_SEEDS
from warp_lattice.experiment.dataset import Dataset
from warp_lattice.experiment.figures import FIGURES
from warp_lattice.experiment.statements import Verdict

CAPTIONS = {
    "fig13": "Absolute average length deviation during the runtime, single runs (the thesis: 20, 67, 99, 180 nodes).",
    "fig14": "The same for every seed of two members, and their mean.",
    "fig15": "% length deviation during the runtime, mean of the seeds, every node count.",
    "fig16": "Connections of every member, the FCC/HCP/SCP references and the Laman line 3N-6.",
    "fig17": "Mean strut length and the sphere packing threshold of Appendix I.1.",
    "fig18": "% length deviation of every run before compression.",
    "fig19": "% length deviation of every run after compression.",
    "fig20": "Mean % length deviation of the seeds, before and after compression.",
    "fig21": "Valence distribution of every member (mean of the seeds).",
    "fig22": "Average valence of every run before compression.",
    "fig23": "Average valence of every run after compression.",
    "fig24": "Average valence of the members, the references and a logarithmic fit.",
    "fig25": "PCA of the members' valence distributions.",
    "fig26": "Indicative members after the gravity test (front view).",
    "fig27": "Average |strain| under gravity.",
    "fig28": "Average |strain| divided by N.",
    "fig29": "Average node displacement under gravity.",
    "fig30": "Centroid displacement under gravity.",
    "fig31": "Compressed / tensioned strut ratio.",
    "fig32": "Pairwise correlations of the measurements, beside the thesis's values.",
}


def _fill_lines(recs) -> list[str]:
    """How the runs' states fill the cube (the fill measures of each state, ``analysis.fill``)."""
    lines = []
    for state in ("before_compression", "after_compression"):
        fills = [f for r in recs if (f := ((r.get("states") or {}).get(state) or {}).get("fill")) and
                 f.get("available")]
        if not fills:
            continue
        tail = "."
        if state == "after_compression":
            passed = [r for r in recs if r.get("converged") and not r.get("unfilled")]
            kept = sum(1 for r in passed if r.get("kept"))
            tail = (f"; {len(passed)} of {len(recs)} runs converged with a final lattice that passes the [fill] "
                    "thresholds" + (f", {kept} of them with {'its' if kept == 1 else 'their'} before-compression "
                                    "lattice (the lattice after the compressions failed them: fill.keep_before)"
                                    if kept else "") + ".")
        lines.append(
            f"- Fill of the {state.replace('_', ' ')} states ({len(fills)}; s = the mean strut length): coverage "
            f"{min(f['coverage'] for f in fills):.3f} at least, interior void {max(f['void'] for f in fills):.3f} s "
            f"at most, top gap {max(f['top_gap'] for f in fills):.3f} s at most, "
            f"{sum(f['nodes_outside'] for f in fills)} nodes and {sum(f['struts_outside'] for f in fills)} struts "
            "outside" + tail)
    return lines


def _bracing_lines(recs) -> list[str]:
    """The final lattices' mechanisms and their bracing (the measurements above are of the lattices as the method
    made them, as the thesis's; the braced frames are the ones a run hands on)."""
    checked = [b for r in recs if (b := r.get("bracing"))]
    if not checked:
        return []
    loose = [b for b in checked if b["mechanisms_before"]]
    braced = [b for b in checked if b.get("braced")]
    line = (f"- Rigidity of the final lattices ({len(checked)} checked): {len(checked) - len(loose)} rigid as the "
            f"method made them, {len(loose)} with mechanisms ({sum(b['mechanisms_before'] for b in loose)} in all, "
            f"at most {max((b['mechanisms_before'] for b in loose), default=0)} in one run)")
    if braced:
        added = [x for b in braced for x in b.get("lengths_rel") or []]
        span = f", {min(added):.2f}-{max(added):.2f} mean strut lengths" if added else ""
        line += (f"; braced: {sum(b['added'] for b in braced)} struts added{span}, "
                 f"{sum(1 for b in braced if b['rigid'])} of {len(braced)} rigid after")
        left = [b for b in braced if not b["rigid"]]
        if left:
            from collections import Counter

            from warp_lattice.analysis.bracing import REASONS

            reasons = Counter(b.get("unbraced_reason") or "not recorded" for b in left)
            line += " (not: " + "; ".join(f"{k} run{'s' if k != 1 else ''}: {REASONS.get(r, r)}"
                                        for r, k in sorted(reasons.items())) + ")"
        line += "."
    else:
        line += "; not braced (structure.brace = false)."
    return [line]


def _population_lines(ds: Dataset, run_info: dict) -> list[str]:
    counts, seeds = ds.counts, ds.seeds
    recs = ds.records
    converged = sum(1 for r in recs if r.get("converged"))
    cfg = ds.manifest.get("config", {})
    thesis = counts == list(THESIS_COUNTS) and len(seeds) == THESIS_SEEDS
    lines = [
        f"- Scene `{cfg.get('scene', '?')}`; {len(counts)} node counts ({_counts_text(counts)}), seeds "
        f"{', '.join(map(str, seeds))}: {len(recs)} runs in the store"
        + (" (the thesis's population)." if thesis else
           f" (a reduced population: the thesis has {len(THESIS_COUNTS)} counts x {THESIS_SEEDS} seeds)."),
        f"- Converged (end of the last compression): {converged} of {len(recs)}."
        + ("" if converged == len(recs) else " Not converged: " + ", ".join(
            f"{r['task']['nodes']} nodes seed {r['task']['seed']} ({r.get('phase')})"
            for r in recs if not r.get("converged")) + "."),
    ]
    lines.extend(_fill_lines(recs))
    lines.append(_pace_line(ds.manifest.get("parameters", {}).get("controller", {}),
                            ds.manifest.get("parameters", {}).get("compression", {})))
    lines.extend(_bracing_lines(recs))
    if cfg.get("overrides"):
        lines.append(f"- Parameters changed from the scene's defaults for every run: `{cfg['overrides']}`"
                     " (the thesis's experiment uses the defaults).")
    failed = [f"{r['task']['nodes']} nodes seed {r['task']['seed']} {name} ({err})"
              for r in recs for name, err in (r.get("analysis_errors") or {}).items()]
    if failed:
        lines.append(f"- States the analysis could not take ({len(failed)}; their measurements are left out): "
                     + "; ".join(failed) + ".")
    sim_s = sum(r.get("wall_time_s") or 0 for r in recs)
    ana_s = sum(r.get("analysis_time_s") or 0 for r in recs)
    devices = Counter(str(r.get("device")) for r in recs)
    lines.append(f"- Compute: {sim_s:.0f} s of simulation and {ana_s:.0f} s of analysis summed over the runs; "
                 f"devices {dict(devices)}" + (f"; this invocation's wall time {run_info['wall_s']:.0f} s"
                                               if run_info.get("wall_s") else "") + ".")
    lines.append("- Averages per node count are over the seeds (the thesis's \"mean solution\"); a value a run "
                 "lacks (e.g. no compressed/tensioned ratio without tensioned struts) is left out of its mean.")
    return lines


def _pace_line(controller: dict, compression: dict) -> str:
    """Which pace the runs stepped at (``controller.pace``) and when a lattice counted as still
    (``controller.still_fraction``)."""
    f = controller.get("still_fraction", 0.0) or 0.0
    still = (f" Still: at most floor({f:g} N) nodes moving at the equilibrium speed or faster "
             f"(`controller.still_fraction = {f:g}`), not the thesis's no node." if f > 0 else
             " Still: no node moving at the equilibrium speed or faster (the thesis's test).")
    fb = controller.get("still_fraction_between", -1.0)
    if fb is not None and fb >= 0:
        still += (f" In the holds and the relaxes before the last: at most floor({fb:g} N) nodes "
                  f"(`controller.still_fraction_between = {fb:g}`)." if fb > 0 else
                  " In the holds and the relaxes before the last: no node (`controller.still_fraction_between = 0`).")
    if controller.get("pace", "thesis") == "spacing":
        k = controller.get("spacing_pad_stroke", 0) or 0
        stroke = f"; a pad stroke of L / 2 in at most {k:,} iterations" if k > 0 else ""
        return (f"- Pace: `spacing` (l0 {controller.get('spacing_l0_step'):g} s, equilibrium speed "
                f"{controller.get('spacing_v_eps'):g} s and pad {controller.get('spacing_pad_step'):g} s an "
                f"iteration, s the expected spacing{stroke}), not the thesis's." + still)
    return (f"- Pace: the thesis's (`controller.pace = \"thesis\"`: l0 step {controller.get('l0_step', 1e-4):g} L, "
            f"equilibrium speed {controller.get('v_eps', 1e-5):g} L, the pad {compression.get('pad_step_ratio', 1.0):g}"
            " l0 step an iteration; 0.1, 0.01 and 0.1 in the cube of side 1000)." + still)


def _counts_text(counts: Sequence[int]) -> str:
    if len(counts) <= 12:
        return ", ".join(map(str, counts))
    return f"{counts[0]}, {counts[1]}, ... {counts[-1]}"


def _md(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def verdict_table(verdicts: Sequence[Verdict]) -> list[str]:
    out = ["| # | Fig. | The thesis says | This reproduction | Verdict | Criterion | Why it differs |",
           "| --- | --- | --- | --- | --- | --- | --- |"]
    for k, v in enumerate(verdicts, 1):
        mark = {"agrees": "**agrees**", "differs": "**differs**"}.get(v.verdict, v.verdict)
        out.append(f"| {k} | {v.figure} | {_md(v.claim)} | {_md(v.measured)} | {mark} | {_md(v.criterion)} "
                   f"| {_md(v.why)} |")
    return out


def why_lines(verdicts: Sequence[Verdict]) -> list[str]:
    """The differences by class (see :mod:`.explanations`)."""
    from warp_lattice.experiment.explanations import CLASSES

    differs = [(k, v) for k, v in enumerate(verdicts, 1) if v.verdict == "differs"]
    lines = ["Each difference is classed: " + "; ".join(f"({c}) {t}" for c, t in CLASSES.items()) + ". The "
             "ablations cited are in `ablations/`, each with the command that reproduces it.", ""]
    for c, t in CLASSES.items():
        nums = [str(k) for k, v in differs if v.why.startswith(f"({c})")]
        lines.append(f"- ({c}) {t}: " + (", ".join(nums) if nums else "none"))
    return lines


def write_report(path: Path, ds: Dataset, verdicts: Sequence[Verdict], figures: Sequence[Path],
                 figure_errors: dict[str, str], run_info: dict | None = None,
                 ablations: Sequence[str] = ()) -> Path:
    """Write ``report.md`` (figures linked relative to it); ``ablations``: the lines of its ablations section."""
    run_info = run_info or {}
    tally = Counter(v.verdict for v in verdicts)
    lines = ["# The thesis's experiment, reproduced", "",
             "The experiment of *Topological Self-Organisation* (2007), section 4: lattices in a cube of side 1000, "
             "node counts 4 to 240, five seeds each, measured before and after the three compressions, averaged per "
             "node count, compared with engineered FCC/HCP/SCP lattices. Generated by `warp-lattice experiment`.", "",
             "## What ran", "", *_population_lines(ds, run_info), "",
             "## The thesis's statements and this reproduction", "",
             f"{tally.get('agrees', 0)} agree, {tally.get('differs', 0)} differ, "
             f"{tally.get('not testable', 0)} cannot be tested on this data.", "",
             "How a verdict is reached: each statement has the explicit criterion in its row, computed from the "
             "data in `runs.csv` / `means.csv` / `references.csv`. \"agrees\": the criterion holds; \"differs\": it "
             "does not; \"not testable\": the data cannot decide (the reason is given). Shared conventions: trends "
             f"are Spearman's rho against N (|rho| >= {st.TREND_RHO}, or {st.WEAK_TREND_RHO} for the thesis's "
             f"hedged \"appears to\"), on at least {st.MIN_COUNTS} node counts; comparisons with a reference "
             "interpolate it linearly in N between its lattices, without extrapolating, and must hold at "
             f"{100 * st.MAJORITY:.0f} % of the counts compared; \"higher N\" means N >= {st.LARGE_N}; the "
             "after-compression state unless said otherwise. The thresholds are constants of "
             "`warp_lattice/experiment/statements.py`.", "",
             *verdict_table(verdicts), "",
             "## Why the differences", "", *why_lines(verdicts), "",
             "## Figures", ""]
    for p in figures:
        key = p.name.split("_")[0]
        lines += [f"**{key.replace('fig', 'Figure ')}.** {CAPTIONS.get(key, '')}", "",
                  f"![{key}](figures/{p.name})", ""]
    missing = [name for name in FIGURES if name not in {p.name for p in figures}]
    if figure_errors or missing:
        lines += ["Figures not drawn: " + "; ".join(f"`{n}` ({figure_errors.get(n, 'not written')})"
                                                   for n in missing), ""]
    lines += [*ablations, "## Method notes", "",
              "- The 82 node counts are a reconstruction (the thesis does not list them): see "
              "`warp_lattice/experiment/counts.py`.",
              "- The engineered references are the lattices with a whole number of nodes per cube edge and the "
              "largest lattice of each kind with at most N nodes for every N of the experiment "
              "(`warp_lattice/experiment/engineered.py`); FCC in close-packed layers.",
              "- The structural test is the thesis's (Appendix I.10: k = 1/12, no envelope, a floor at the lowest "
              "node, 1000 iterations), with a gravity step of 1e-4 of the mean strut length, since the thesis "
              "gives no number (`warp_lattice/analysis/structure.py`). Absolute strains and displacements scale "
              "with that choice; the comparisons between topologies and the ratio do not depend on it as much.",
              "- Figure 32: correlations are computed over the per-count means after compression (the thesis's "
              "figure 39 plots the after-compression members). The thesis prints \"(k/8)\" good correlations per "
              "row, but counted from its own values at |r| > 0.7 several differ (Nodes: 5, printed 6); the checks "
              "here count from the values.",
              "- Where the generator departs from the literal thesis (its controller rules, each a switch of "
              "`[controller]`), see README.md and `ablations/rules_off_seed1`.", "",
              "## Files", "",
              "`runs/` (one JSON per run: log, states, lattices, analyses), `runs.csv`/`runs.json` (one row per run "
              "and state), `means.csv`/`means.json` (per node count and state), `logs.csv`/`logs.json`, "
              "`references.csv`/`references.json`, `pca.json`, `correlation.csv`/`correlation.json`, "
              "`statements.csv`/`statements.json`, `figures/`.", ""]
    path.write_text("\n".join(lines))
    return path
