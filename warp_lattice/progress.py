"""Terminal progress (rich, only on a terminal) and the closing summary table."""

from __future__ import annotations

import sys
from typing import TextIO

PHASE_LABELS = {
    "grow": "growth",
    "pad_down": "compression {k}/{n}: pad down {pad}",
    "pad_hold": "compression {k}/{n}: waiting for equilibrium",
    "pad_up": "compression {k}/{n}: pad up {pad}",
    "relax": "relax {done}/{n}: waiting for equilibrium",
    "done": "done, finishing: fill, rigidity, outputs",
}
"""The live line's words for the controller's phases; any other phase is shown by its name. The line stays on
``done`` while the run measures, braces and writes its final lattice (minutes at 10^6 nodes: the rank check)."""
WITHIN = {"pad_down": (0.0, 0.45), "pad_hold": (0.45, 0.5), "pad_up": (0.5, 0.95), "relax": (0.95, 1.0)}
"""Where each phase of one compression lies in that compression's share of the bar (the pad travel takes most
iterations); the pad's position moves the bar within pad_down and pad_up."""


def _phase_name(controller) -> str:
    phase = controller.phase
    return str(getattr(phase, "value", phase))


def pad_travel(controller) -> float | None:
    """How far the pad is from the top towards its lowest height, 0..1 (None without a pad that travels)."""
    top, bottom = getattr(controller, "pad_top", None), getattr(controller, "pad_bottom", None)
    pad = getattr(controller, "pad", None)
    if top is None or bottom is None or pad is None or not top > bottom:
        return None
    return min(max((top - pad) / (top - bottom), 0.0), 1.0)


def phase_label(controller) -> str:
    """What the run is doing, in words: ``growth``, ``compression 2/3: pad down 47%``, ``... waiting for
    equilibrium``; a phase this module does not know is shown by its name."""
    name = _phase_name(controller)
    template = PHASE_LABELS.get(name)
    if template is None:
        return name
    n = controller.compression.count
    done = controller.compressions
    travel = pad_travel(controller)
    pad = "" if travel is None else f"{100 * (travel if name == 'pad_down' else 1 - travel):.0f}%"
    return template.format(k=min(done + 1, n), n=n, done=done, pad=pad).rstrip()


def progress_fraction(controller) -> float:
    """The share of the planned phases done, 0..1: growth is 0, each of the ``compression.count`` compressions an
    equal share (within it the pad's travel), ``done`` is 1. Never the share of ``max_iterations``.

    A controller with a ``progress()`` method (a new kind of phase plan) is asked instead; a phase this function
    does not know counts the compressions done."""
    own = getattr(controller, "progress", None)
    if callable(own):
        return min(max(float(own()), 0.0), 1.0)
    name = _phase_name(controller)
    n = controller.compression.count
    if name == "done":
        return 1.0
    if name == "grow" or n <= 0:
        return 0.0
    done = controller.compressions
    span = WITHIN.get(name)
    if span is None:
        return min(done / n, 1.0)
    lo, hi = span
    if name == "relax":  # the compression it follows is counted in done already
        done -= 1
    travel = pad_travel(controller)
    if name in ("pad_down", "pad_up") and travel is not None:
        part = travel if name == "pad_down" else 1.0 - travel
        within = lo + (hi - lo) * part
    else:
        within = lo
    return min(max((done + within) / n, 0.0), 1.0)


def _elapsed(seconds: float) -> str:
    s = int(seconds)
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


def status_line(iteration: int, controller, stats, elapsed: float, width: int = 80) -> tuple[int, float, str]:
    """(bar width, fraction, text after the bar) of the live line, all within ``width`` columns.

    The line is the bar (at a fixed place), the percentage and the phase in words, then as room allows the
    iteration, the time, the valence range, l0 and max |v|; nothing is cut in the middle of a field (a label too
    long for a narrow terminal ends in ``~``).
    """
    fraction = progress_fraction(controller)
    bar = BAR_WIDTH if width >= 72 else 8
    room = width - 1 - bar - 1  # a terminal's last column is often the cursor's
    text = f"{100 * fraction:3.0f}% {phase_label(controller)}"
    if len(text) > room:
        text = text[: room - 1] + "~"
    optional = [f"it {iteration:,}", _elapsed(elapsed)]
    if stats is not None:
        optional.append(f"v {stats.min_valence}..{stats.max_valence}")
    optional.append(f"l0 {controller.l0:.4g}")
    if stats is not None:
        optional.append(f"|v| {stats.max_speed:.1e}")
    for f in optional:
        if len(text) + 1 + len(f) > room:
            break
        text += " " + f
    return bar, fraction, text


BAR_WIDTH = 12


class LiveProgress:
    """The live line on a terminal: a bar over the planned phases, the percentage, the phase in words, and what
    fits of the iteration, time, valence range, l0 and max |v|; at most 80 columns (less on a narrower terminal)."""

    def __init__(self, stream: TextIO | None = None, width: int | None = None):
        import time

        from rich.console import Console
        from rich.live import Live

        self.console = Console(file=stream or sys.stderr, width=width)
        self.live = Live("", console=self.console, transient=True, auto_refresh=False)
        self.started = time.monotonic()
        self.last = ""

    @property
    def width(self) -> int:
        return min(self.console.width, 80)

    def __enter__(self):
        self.live.__enter__()
        return self

    def __exit__(self, *exc):
        self.live.__exit__(*exc)

    def render(self, iteration, controller, stats):
        """The rich Text of the line (its plain text in ``self.last``)."""
        import time

        from rich.text import Text

        bar, fraction, rest = status_line(iteration, controller, stats, time.monotonic() - self.started, self.width)
        filled = round(bar * fraction)
        text = Text(no_wrap=True, overflow="crop")
        text.append("━" * filled, style="magenta")
        text.append("━" * (bar - filled), style="grey23")
        text.append(" " + rest)
        self.last = text.plain
        return text

    def __call__(self, iteration, controller, stats) -> None:
        self.live.update(self.render(iteration, controller, stats), refresh=True)


def _not_converged(report: dict) -> str:
    """The summary's word for a run that ended unconverged with no fill failure: its phase, and its guard where the
    run stopped at it."""
    limit = report.get("iteration_limit")
    if limit and report["iterations"] >= limit and not report.get("interrupted"):
        return (f"false (in {report['phase']}: stopped at the guard of {limit:,} iterations; a larger "
                f"--max-iterations may let it finish; a run given --checkpoint FILE goes on with --resume FILE "
                f"--max-iterations M, M > {limit:,})")
    return f"false (in {report['phase']})"


def summary_rows(report: dict) -> list[tuple[str, str]]:
    """(label, value) rows of a run report."""
    rows = [("scene", report["scene"]), ("device", report["device"]), ("nodes", str(report["nodes"])),
            ("seed", str(report["seed"])), ("iterations", str(report["iterations"])),
            ("converged", "true" if report["converged"] else
             f"false (does not fill: {'; '.join(report['unfilled'])})" if report.get("unfilled") else
             _not_converged(report)),
            ("compressions", str(report["compressions"])), ("wall time", f"{report['wall_time_s']:.1f} s"
                                                 + (" (graphs)" if report.get("stepping") == "graphs" else ""))]
    if report.get("interrupted"):
        rows.append(("interrupted", "true"))
    for name in ("before_compression", "after_compression"):
        s = report["states"].get(name)
        if s:
            rows.append((name.replace("_", " "),
                         f"l0 {s['l0']:.4g}  springs {s['springs']} (3N-6 = {s['laman']})  "
                         f"avg valence {s['average_valence']:.3f}  deviation {s['mean_abs_deviation_pct']:.2f}%"))
            f = s.get("fill")
            if f and f.get("available"):
                rows.append(("", f"fill: coverage {f['coverage']:.3f}  void {f['void']:.3f} s  top gap "
                                 f"{round(f['top_gap'], 3) + 0.0:.3f} s  struts outside {f.get('struts_outside', 0)} "
                                 f"(up to {f.get('strut_exit', 0.0):.3f} s)"))
    kept = report.get("kept")
    if kept:
        rows.append(("final lattice", f"the lattice {kept['state'].replace('_', ' ')} (the one after the "
                                      f"compressions fails: {'; '.join(kept['why'])}; fill.keep_before)"))
    b = report.get("bracing")
    if b:
        rows.append(("rigidity", bracing_line(b)))
    elif not (report.get("parameters") or {}).get("structure", {}).get("rigidity_check", True):
        rows.append(("rigidity", "not checked (structure.rigidity_check = false): no rank, no bracing"))
    return rows


def bracing_line(b: dict) -> str:
    """One line of a report's ``bracing``: the rank before and after, the struts added and their lengths."""
    check = b["check_before"]
    how = f"[{check['method']}{'' if check['exact'] else ', not converged'}]"
    if not b.get("braced"):
        return (f"rank {b['rank_before']} of {b['needed']} needed, {b['mechanisms_before']} mechanisms, not braced "
                f"(structure.brace = false) {how}")
    if not b["mechanisms_before"]:
        return f"rank {b['rank_before']} of {b['needed']} needed: rigid, no strut added {how}"
    rel = b["lengths_rel"]
    span = f", {min(rel):.2f}-{max(rel):.2f} mean lengths" if rel else ""
    line = (f"rank {b['rank_before']} -> {b['rank_after']} of {b['needed']} needed: {b['added']} struts added for "
            f"{b['mechanisms_before']} mechanisms{span} {how}")
    if b["over_band"]:
        line += f"; {len(b['over_band'])} nodes past the valence band (no brace within it)"
    if b["mechanisms_after"]:
        from warp_lattice.analysis.bracing import REASONS

        why = REASONS.get(b.get("unbraced_reason") or "", "no candidate removes them")
        line += f"; {b['mechanisms_after']} mechanisms left: {why} (candidates within {b['radius']:g} mean lengths)"
    return line


def print_summary(rows: list[tuple[str, str]], stream: TextIO | None = None) -> None:
    """Plain aligned two-column table (the same on a terminal and in a pipe).

    A reader that stops early (``| head``) ends the table quietly: the rest is dropped, the command's work and its
    exit status stand.
    """
    width = max(len(k) for k, _ in rows)
    print_lines([f"{k:<{width}}  {v}" for k, v in rows], stream)


def print_lines(lines: list[str], stream: TextIO | None = None) -> None:
    """Lines to ``stream`` (stdout); a reader that stops early (``| head``) ends them quietly."""
    stream = stream or sys.stdout
    try:
        for line in lines:
            print(line, file=stream)
        stream.flush()
    except (BrokenPipeError, OSError):  # a reader gone, or the terminal of a closed session (EIO)
        silence_stdout(stream)


def silence_stdout(stream: TextIO | None = None) -> None:
    """After a BrokenPipeError on ``stream`` (stdout): point its descriptor at /dev/null, so that what is still
    buffered, and Python's flush at exit, go nowhere instead of raising again."""
    import os

    stream = stream or sys.stdout
    try:
        fd = stream.fileno()
    except (AttributeError, OSError, ValueError):  # not a file (a test's capture): nothing to redirect
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    finally:
        os.close(devnull)
