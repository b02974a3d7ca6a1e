"""The live line: the phase in words, a bar over the planned phases (never max_iterations), at most 80 columns."""

import io
import json
from types import SimpleNamespace

import pytest

from warp_lattice import load_scene, simulate
from warp_lattice.cli import main
from warp_lattice.progress import LiveProgress, phase_label, progress_fraction, status_line, summary_rows

STATS = SimpleNamespace(min_valence=3, max_valence=12, max_speed=1.23e-3)


def ctrl(phase, compressions=0, pad=1000.0, count=3):
    return SimpleNamespace(phase=SimpleNamespace(value=phase), compressions=compressions, pad=pad, pad_top=1000.0,
                           pad_bottom=500.0, l0=123.456, compression=SimpleNamespace(count=count))


def a_whole_run(count=3):
    """The controller's states in order over a run: growth, then per compression the pad down in steps, the hold,
    the pad up in steps, the relax; then done."""
    yield ctrl("grow", count=count)
    for k in range(count):
        for pad in (1000.0, 875.0, 750.0, 625.0, 500.0):
            yield ctrl("pad_down", k, pad, count)
        yield ctrl("pad_hold", k, 500.0, count)
        for pad in (500.0, 750.0, 1000.0):
            yield ctrl("pad_up", k, pad, count)
        yield ctrl("relax", k + 1, 1000.0, count)
    yield ctrl("done", count, 1000.0, count)


def test_labels_name_the_phase_the_compression_and_the_pad():
    assert phase_label(ctrl("grow")) == "growth"
    assert phase_label(ctrl("pad_down", 1, 750.0)) == "compression 2/3: pad down 50%"
    assert phase_label(ctrl("pad_hold", 1, 500.0)) == "compression 2/3: waiting for equilibrium"
    assert phase_label(ctrl("pad_up", 2, 875.0)) == "compression 3/3: pad up 75%"
    assert phase_label(ctrl("relax", 2)) == "relax 2/3: waiting for equilibrium"
    assert phase_label(ctrl("done", 3)).startswith("done, finishing")


def test_an_unknown_phase_is_shown_by_its_name_and_the_bar_counts_compressions():
    c = ctrl("refill", compressions=1)
    assert phase_label(c) == "refill"
    assert progress_fraction(c) == pytest.approx(1 / 3)
    c = ctrl("contract_envelope", compressions=2)
    assert phase_label(c) == "contract_envelope" and progress_fraction(c) == pytest.approx(2 / 3)
    c.progress = lambda: 0.8  # a controller that knows its own progress is asked
    assert progress_fraction(c) == pytest.approx(0.8)


def test_the_bar_rises_through_a_whole_run_and_ends_full():
    fractions = [progress_fraction(c) for c in a_whole_run()]
    assert fractions[0] == 0.0 and fractions[-1] == 1.0
    assert all(b >= a for a, b in zip(fractions, fractions[1:], strict=False)), fractions
    assert 0.3 < progress_fraction(ctrl("pad_down", 1, 1000.0)) < 0.34  # the second compression starts at 1/3


def test_no_compressions_planned():
    assert progress_fraction(ctrl("grow", count=0)) == 0.0 and progress_fraction(ctrl("done", count=0)) == 1.0


@pytest.mark.parametrize("width", [80, 60, 40, 120])
def test_every_line_fits_its_width_with_its_label_whole(width):
    for c in list(a_whole_run()) + [ctrl("a_phase_with_a_name_from_the_future", 1)]:
        bar, fraction, rest = status_line(1_234_567, c, STATS, 3725.0, min(width, 80))
        line = f"{'x' * bar} {rest}"
        assert len(line) < min(width, 80), line
        if width >= 60:
            assert f"% {phase_label(c)}" in rest and "~" not in rest
        if width >= 80:
            assert "it 1,234,567" in rest and "1:02:05" in rest


def test_the_live_line_in_a_terminal_of_80_columns():
    out = io.StringIO()
    with LiveProgress(stream=out, width=80) as bar:
        for c in a_whole_run():
            text = bar.render(40_000, c, STATS)
            assert len(bar.last) < 80 and f"% {phase_label(c)} it 40,000" in bar.last, bar.last
            assert text.plain == bar.last
    assert "max_iterations" not in out.getvalue()


def test_a_real_run_reports_progress_to_the_end(tmp_path):
    """simulate() drives the line from the controller itself: growth, the three compressions, done at 100 %."""
    seen = []

    class Recording(LiveProgress):
        def __call__(self, iteration, controller, stats):
            self.render(iteration, controller, stats)
            seen.append((phase_label(controller), progress_fraction(controller), self.last))

    scene = load_scene("cube").replace(simulation={"nodes": 8, "seed": 1})
    with Recording(stream=io.StringIO(), width=80) as bar:
        result = simulate(scene, "cpu", progress=bar, progress_every=500)
    assert result.converged
    labels = [s[0] for s in seen]
    assert labels[0] == "growth" and labels[-1].startswith("done") and seen[-1][1] == 1.0
    assert any(label.startswith("compression 3/3: pad down") for label in labels)
    fractions = [s[1] for s in seen]
    assert all(b >= a for a, b in zip(fractions, fractions[1:], strict=False))
    assert all(len(s[2]) <= 80 for s in seen)


def test_the_summary_says_a_run_stopped_at_its_guard_and_how_to_go_on(tmp_path):
    """An unconverged end at the iteration limit names the limit and the flags that lift or continue it; an end in
    mid-run for another reason (here the limit not reached) says only the phase."""
    report = tmp_path / "r.json"
    assert main(["run", "cube", "--nodes", "30", "--max-iterations", "500", "--report", str(report), "--quiet"]) == 1
    data = json.loads(report.read_text())
    assert data["iteration_limit"] == 500
    row = dict(summary_rows(data))["converged"]
    assert row.startswith("false (in grow: stopped at the guard of 500 iterations")
    assert "--max-iterations" in row and "--resume" in row
    data["iterations"] = 499
    assert dict(summary_rows(data))["converged"] == "false (in grow)"
