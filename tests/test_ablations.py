"""The ablations beside a report: read from their folders, compared, drawn, and the report's section."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from warp_lattice.errors import OutputError
from warp_lattice.experiment.ablations import ablation_section, draw_verdicts, load_ablation, load_ablations

ORDER = ["laman", "deviation_spread", "valence_between", "strain_between"]
REPORT = {"laman": "differs", "deviation_spread": "agrees", "valence_between": "differs", "strain_between": "differs"}


def _statements(path: Path, verdicts: dict[str, str]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, ["key", "figure", "verdict"])
        w.writeheader()
        for k, v in verdicts.items():
            w.writerow({"key": k, "figure": "16", "verdict": v})


def _one_seed_folder(root: Path) -> Path:
    """Two one-seed settings and a five-seed one compared with the report."""
    folder = root / "damping"
    _statements(folder / "a" / "statements.csv", {"laman": "differs", "deviation_spread": "not testable",
                                                 "valence_between": "agrees", "strain_between": "differs"})
    _statements(folder / "b" / "statements.csv", {"laman": "differs", "deviation_spread": "not testable",
                                                 "valence_between": "differs", "strain_between": "agrees"})
    _statements(folder / "b5" / "statements.csv", {"laman": "differs", "deviation_spread": "differs",
                                                  "valence_between": "differs", "strain_between": "differs"})
    (folder / "ablation.toml").write_text(
        'title = "The damping"\nquestion = "Does it move a verdict?"\ncommand = "warp-lattice experiment --out b"\n'
        'default = "0.95"\n'
        '[[setting]]\nlabel = "0.95"\nsource = "a/statements.csv"\nseeds = 1\n'
        '[[setting]]\nlabel = "0.99"\nsource = "b/statements.csv"\nseeds = 1\n'
        '[[setting]]\nlabel = "0.99, 5 seeds"\nsource = "b5/statements.csv"\nseeds = 5\nagainst = "report"\n')
    return folder


def _json_folder(root: Path) -> Path:
    """A JSON source whose settings judge only some statements."""
    folder = root / "gravity"
    folder.mkdir(parents=True)
    data = {"ratios": {"0.0001": {"verdicts": {"strain_between": {"verdict": "differs", "measured": "x"}}},
                       "0.001": {"verdicts": {"strain_between": {"verdict": "agrees", "measured": "y"}}}},
            "rows": [{"verdicts": {"strain_between": {"verdict": "differs", "measured": "z"}}}]}
    (folder / "gravity.json").write_text(json.dumps(data))
    (folder / "ablation.toml").write_text(
        'title = "The gravity step"\nquestion = "A decade up?"\ncommand = "python bench/ablation_gravity.py"\n'
        'default = "1e-4"\n'
        '[[setting]]\nlabel = "1e-4"\nsource = "gravity.json"\nkey = ["ratios", "0.0001", "verdicts"]\nseeds = 5\n'
        '[[setting]]\nlabel = "1e-3"\nsource = "gravity.json"\nkey = ["ratios", "0.001", "verdicts"]\nseeds = 5\n'
        '[[setting]]\nlabel = "row 0"\nsource = "gravity.json"\nkey = ["rows", "0", "verdicts"]\nseeds = 5\n')
    return folder


def test_an_ablation_reads_its_settings_and_finds_the_verdicts_that_move(tmp_path):
    ab = load_ablation(_one_seed_folder(tmp_path))
    assert [s.label for s in ab.settings] == ["0.95", "0.99", "0.99, 5 seeds"]
    assert ab.settings[0].verdicts["valence_between"] == "agrees" and ab.settings[2].seeds == 5
    # against the default: two move; "not testable" moves nothing; against the report: only deviation_spread
    assert sorted(ab.moves(REPORT)) == [("deviation_spread", "0.99, 5 seeds", "differs", "agrees"),
                                        ("strain_between", "0.99", "agrees", "differs"),
                                        ("valence_between", "0.99", "differs", "agrees")]


def test_a_json_source_is_followed_by_its_key_path_through_mappings_and_lists(tmp_path):
    ab = load_ablation(_json_folder(tmp_path))
    assert [dict(s.verdicts) for s in ab.settings] == [{"strain_between": "differs"}, {"strain_between": "agrees"},
                                                      {"strain_between": "differs"}]
    assert ab.moves(REPORT) == [("strain_between", "1e-3", "agrees", "differs")]


def test_the_folders_are_read_by_name_and_the_section_names_each_ablation_its_figure_and_its_moves(tmp_path):
    _one_seed_folder(tmp_path)
    _json_folder(tmp_path)
    (tmp_path / "notes").mkdir()  # a folder without ablation.toml is not an ablation
    found = load_ablations(tmp_path)
    assert [a.name for a in found] == ["damping", "gravity"]
    figures = {a.name: draw_verdicts(a, ORDER, REPORT, tmp_path / "figures" / f"ablation_{a.name}.png")
               for a in found}
    text = "\n".join(ablation_section(found, ORDER, REPORT, figures))
    assert "### The damping" in text and "### The gravity step" in text
    assert "![damping](figures/ablation_damping.png)" in text and "    warp-lattice experiment --out b" in text
    assert f"`{tmp_path / 'damping'}/`." in text  # the folder as given
    assert ("at 0.99 (against 0.95): 3 (valence_between) agrees -> differs, 4 (strain_between) differs -> agrees; "
            "at 0.99, 5 seeds (against report): 2 (deviation_spread) agrees -> differs.") in text
    assert "at 1e-3 (against 1e-4): 4 (strain_between) differs -> agrees." in text


def test_the_verdict_figure_colours_each_cell_and_frames_a_moved_one(tmp_path):
    import matplotlib.image as mpimg
    import numpy as np

    ab = load_ablation(_json_folder(tmp_path))
    path = draw_verdicts(ab, ORDER, REPORT, tmp_path / "g.png")
    img = mpimg.imread(path)[..., :3]
    green = np.all(np.abs(img - np.array([0x4C, 0x9F, 0x70]) / 255) < 0.02, axis=-1).sum()
    red = np.all(np.abs(img - np.array([0xD1, 0x49, 0x5B]) / 255) < 0.02, axis=-1).sum()
    black = np.all(img < 0.05, axis=-1).sum()
    assert red > 3 * green > 0  # one row: the report, 1e-4 and row 0 differ, 1e-3 agrees
    assert black > 200  # the frame of the moved cell (text alone is far less)
    unmoved = load_ablation(_one_seed_folder(tmp_path))
    assert draw_verdicts(unmoved, ORDER, REPORT, tmp_path / "d.png").stat().st_size > 5000


@pytest.mark.parametrize("edit,message", [
    (lambda t: t.replace('default = "0.95"', 'default = "0.9"'), "the default '0.9' is none of the settings"),
    (lambda t: t.replace('source = "b/statements.csv"', 'source = "c/statements.csv"'), "does not exist"),
    (lambda t: t.replace('against = "report"', 'against = "1.0"'), "'against' must be 'report' or a setting"),
    (lambda t: t.replace('seeds = 5', 'seeds = 0'), "'seeds' must be a positive integer"),
    (lambda t: t.replace('title = "The damping"', 'title = ""'), "'title' must be a non-empty string"),
    (lambda t: t.replace('label = "0.99"', 'label = "0.95"'), "two settings share a label"),
    (lambda t: t + "[[", "is not valid TOML"),
    (lambda t: t.replace('seeds = 5', 'seedz = 5'), "unknown key 'seedz'"),
    (lambda t: t.replace('title = "The damping"', 'titel = "The damping"'), "unknown key 'titel'"),
    (lambda t: t.replace('seeds = 5', 'seeds = true'), "'seeds' must be a positive integer"),
    (lambda t: t.replace('against = "report"', 'against = "0.99, 5 seeds"'), "cannot be compared with itself"),
    (lambda t: t.split("[[setting]]")[0] + "setting = [1, 2]\n", "no [[setting]] tables"),
    (lambda t: t.replace('source = "b/statements.csv"', 'source = "b"'), "is a folder, not a file"),
], ids=["default", "source", "against", "seeds", "title", "labels", "toml", "unknown-setting-key", "unknown-key",
        "seeds-bool", "itself", "not-tables", "source-folder"])
def test_a_bad_ablation_folder_is_one_line_naming_the_problem(tmp_path, edit, message):
    folder = _one_seed_folder(tmp_path)
    toml = folder / "ablation.toml"
    toml.write_text(edit(toml.read_text()))
    with pytest.raises(OutputError) as err:
        load_ablation(folder)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_verdict_that_is_none_of_the_three_or_text_that_is_not_utf8_is_one_line(tmp_path):
    folder = _one_seed_folder(tmp_path)
    _statements(folder / "b" / "statements.csv", {"laman": "AGREES"})
    with pytest.raises(OutputError, match="gives statement 'laman' the verdict 'AGREES'"):
        load_ablation(folder)
    (folder / "b" / "statements.csv").write_bytes(b"key,verdict\nlaman,\xff\n")
    with pytest.raises(OutputError, match="not UTF-8"):
        load_ablation(folder)
    (folder / "ablation.toml").write_bytes(b'title = "\xff"\n')
    with pytest.raises(OutputError, match="not UTF-8"):
        load_ablation(folder)


def test_a_folder_without_ablations_is_refused_and_one_ablation_given_alone_says_so(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(OutputError, match="holds no ablation folder"):
        load_ablations(tmp_path / "empty")
    folder = _one_seed_folder(tmp_path)
    with pytest.raises(OutputError, match="it is one: give the folder above it"):
        load_ablations(folder)


def test_a_json_path_that_is_not_there_or_not_verdicts_is_one_line(tmp_path):
    folder = _json_folder(tmp_path)
    toml = folder / "ablation.toml"
    text = toml.read_text()
    toml.write_text(text.replace('["ratios", "0.001", "verdicts"]', '["ratios", "0.01", "verdicts"]'))
    with pytest.raises(OutputError, match="has no 'ratios/0.01/verdicts'"):
        load_ablation(folder)
    toml.write_text(text.replace('["ratios", "0.001", "verdicts"]', '["ratios", "0.001"]'))
    with pytest.raises(OutputError, match="is not a mapping of verdicts"):
        load_ablation(folder)
    (folder / "gravity.json").write_text("{")
    with pytest.raises(OutputError, match="is not valid JSON"):
        load_ablation(folder)


def test_the_repository_ablations_are_all_readable_and_judge_known_statements():
    from warp_lattice.experiment.statements import STATEMENTS

    root = Path(__file__).resolve().parents[1] / "docs" / "experiment" / "ablations"
    found = load_ablations(root)
    keys = {s[0] for s in STATEMENTS}
    assert len(found) == len([p for p in root.iterdir() if p.is_dir()])  # every folder has its ablation.toml
    for ab in found:
        assert all(set(s.verdicts) <= keys for s in ab.settings), ab.name


def test_cli_report_only_with_ablations_writes_the_section_and_refuses_a_bad_folder(tmp_path, capsys):
    pytest.importorskip("distributed")
    from warp_lattice.cli import main

    out = tmp_path / "results"
    assert main(["experiment", "--out", str(out), "--counts", "4", "--seeds", "1", "--compressions", "1",
                 "--no-truss", "--no-rigidity"]) == 0
    _one_seed_folder(tmp_path / "abl")
    capsys.readouterr()
    assert main(["experiment", "--out", str(out), "--report-only", "--ablations", str(tmp_path / "abl")]) == 0
    report = (out / "report.md").read_text()
    assert "## Ablations" in report and "### The damping" in report and (out / "figures/ablation_damping.png").is_file()
    assert report.index("## Ablations") < report.index("## Method notes")
    (out / "figures" / "ablation_gone.png").write_bytes(b"")  # an ablation removed since: its figure goes
    assert main(["experiment", "--out", str(out), "--report-only", "--ablations", str(tmp_path / "abl")]) == 0
    assert not (out / "figures" / "ablation_gone.png").exists()
    (tmp_path / "abl" / "damping" / "ablation.toml").write_text('title = "x"\n')
    assert main(["experiment", "--out", str(out), "--report-only", "--ablations", str(tmp_path / "abl")]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "'question' must be a non-empty string" in err
