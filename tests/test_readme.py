"""The README says what the code does: its commands are CI's, its flags exist, its figures are the code's."""

import re
from pathlib import Path

import pytest

from warp_lattice import cli
from warp_lattice.record import usd_size
from warp_lattice.scene import run_length

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
FIRST = "pip install -e . && warp-lattice run cube --nodes 100 --seed 1 --out cube100.usda --report cube100.json"
TESTS = "pip install -e '.[test,analysis]' && python -m pytest -q"


def section(title: str) -> str:
    start = README.index(f"## {title}\n")
    end = README.find("\n## ", start + 1)
    return README[start:end if end > 0 else None]


def test_set_up_has_a_venv_the_python_versions_and_the_two_commands():
    setup = section("Set-up")
    assert "python3 -m venv .venv && . .venv/bin/activate" in setup
    assert "Python 3.10 to 3.13" in setup and "compiles the Warp kernels it uses: about 8 s" in setup
    assert FIRST in setup and TESTS in setup


def test_ci_runs_the_readme_commands_in_a_fresh_venv():
    ci = (ROOT / ".ci" / "run").read_text()
    assert "-m venv" in ci and "mktemp -d" in ci and "trap" in ci
    assert TESTS in ci
    first_run = FIRST.split(" && ", 1)[1]
    assert "pip install -q -e ." in ci and first_run in ci


def test_requires_python_matches():
    assert 'requires-python = ">=3.10"' in (ROOT / "pyproject.toml").read_text()


def test_every_run_flag_in_the_readme_exists():
    parser = cli._parser()
    run = next(a for a in parser._subparsers._group_actions[0].choices.items() if a[0] == "run")[1]
    known = {s for action in run._actions for s in action.option_strings}
    text = section("Command line")
    paragraph = text[text.index("`run` flags:"):text.index("On a terminal")]
    flags = set(re.findall(r"`(--[a-z-]+)", paragraph))
    assert {"--usd-budget", "--states-only", "--frames", "--every"} <= flags
    assert flags <= known, flags - known


@pytest.mark.parametrize("code,name", [(0, "EXIT_CONVERGED"), (1, "EXIT_NOT_CONVERGED"), (2, "EXIT_BAD_INPUT"),
                                       (3, "EXIT_RUN_FAILED"), (4, "EXIT_OUTPUT_FAILED")])
def test_the_exit_status_table(code, name):
    assert getattr(cli, name) == code
    assert re.search(rf"^\| {code} \| ", section("Command line"), re.M)
    assert "| 130 / 143 / 129 |" in section("Command line")


def test_big_runs_quotes_the_size_model():
    big = section("Big runs")
    (node_c, strut_c), (node_a, strut_a) = usd_size.PER_SAMPLE[".usdc"], usd_size.PER_SAMPLE[".usda"]
    assert f"{node_c} bytes a node and {strut_c} a strut in `.usdc`" in big
    assert f"({node_a} and {strut_a} in\n  `.usda`" in big
    f = run_length.RUN_LENGTH_FACTOR
    assert f"{f['thesis']} times the pad's travel at the thesis pace" in big
    assert f"spacing pace {f['spacing']:g} (N / 100)^{run_length.SPACING_GROWTH:g} times" in big
    assert f"and {f['spacing_still']:g} times with\n  the still test" in big
    growth = run_length.BETWEEN_GROWTH
    assert f"{f['spacing_between']:g} (N / 100)^{growth:g} times with the holds' own still test" in big
    assert "1 GB" in big and "--states-only" in big and "--usd-budget" in big


def test_opening_the_usd_says_where_usdview_comes_from_and_what_blender_users_do():
    opening = README[README.index("### Opening the USD"):README.index("## Big runs")]
    assert "usdview** is not in usd-core's wheel" in opening and "from usd-core's tools" not in README
    assert "blender --python warp_lattice/blender_import.py -- cube100.usda" in opening
    assert "Attribute* node named\n  `displayColor`" in opening
    assert (ROOT / "docs" / "cube100_blender.png").is_file()


def test_the_solid_section_names_its_methods_figures_and_exit_status():
    text = section("A printable solid, Rhino and OpenSees")
    assert "`boolean` (default)" in text and "`sdf`" in text and "exit status 2" in text
    assert "docs/cube100_solid.png" in text and (ROOT / "docs" / "cube100_solid.png").is_file()
    from warp_lattice.solid.options import METHODS

    assert set(METHODS) == {"boolean", "sdf"}
