"""Terminal progress (rich, only on a terminal) and the closing summary table."""

from __future__ import annotations

import sys
from typing import TextIO


class LiveProgress:
    """A one-line live status (phase, iteration, l0, valence range, max |v|, compressions)."""

    def __init__(self, max_iterations: int, compressions: int, stream: TextIO | None = None):
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        self.compressions = compressions
        self.console = Console(file=stream or sys.stderr)
        self.bar = Progress(TextColumn("[bold]{task.fields[phase]:<9}"), BarColumn(), TextColumn("{task.description}"),
                            TimeElapsedColumn(), console=self.console, transient=True)
        self.task = self.bar.add_task("", total=max_iterations, phase="grow")

    def __enter__(self):
        self.bar.__enter__()
        return self

    def __exit__(self, *exc):
        self.bar.__exit__(*exc)

    def __call__(self, iteration, controller, stats) -> None:
        desc = (f"it {iteration:>7}  l0 {controller.l0:9.4g}  valence {stats.min_valence}..{stats.max_valence}  "
                f"max|v| {stats.max_speed:8.3g}  compressions {controller.compressions}/{self.compressions}")
        self.bar.update(self.task, completed=iteration, description=desc, phase=controller.phase.value)


def summary_rows(report: dict) -> list[tuple[str, str]]:
    """(label, value) rows of a run report."""
    rows = [("scene", report["scene"]), ("device", report["device"]), ("nodes", str(report["nodes"])),
            ("seed", str(report["seed"])), ("iterations", str(report["iterations"])),
            ("converged", "true" if report["converged"] else f"false (in {report['phase']})"),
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
    return rows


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
    except BrokenPipeError:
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
