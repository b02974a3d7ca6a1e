"""The node counts and seeds of the experiment: the thesis's population, and ``--counts`` / ``--seeds`` parsing.

The thesis (section 4) ran "82 different cases of node numbers ranging from 4 to 240 ... at an
increment of one node for the range of low node numbers (less than 30) and with an increasing
increment after that", five seeds each, but never lists the 82 counts. Its text names these
counts (sections 4.1-4.2, Appendix I.8-I.9): 20, 27, 37, 40, 45, 48, 64, 67, 74, 96, 99, 100,
125, 180, 200, 216 and 240.

:data:`THESIS_COUNTS` is our reconstruction, 82 counts exactly:

* every count from 4 to 29 (26 counts; "an increment of one node" below 30);
* every even count from 30 to 98, plus the odd counts the text names there: 37, 45, 67, 99
  (39 counts);
* every tenth count from 100 to 240, plus 125 and 216 (the SCP cubes 5^3 and 6^3) (17 counts).

So the increments grow 1 -> 2 -> 10, every named count is in, and the five SCP cubes 8, 27, 64,
125 and 216 are all sampled. Where the thesis's own counts differ from ours (it cannot be
checked), per-count comparisons are made at the counts we have.
"""

from __future__ import annotations

from warp_lattice.errors import ParamError

NAMED_COUNTS = (20, 27, 37, 40, 45, 48, 64, 67, 74, 96, 99, 100, 125, 180, 200, 216, 240)
"""Node counts the thesis's text names (figure 13: 20, 67, 99, 180; Appendix I.9: the rest)."""

THESIS_COUNTS: tuple[int, ...] = tuple(sorted(
    set(range(4, 30)) | set(range(30, 100, 2)) | {37, 45, 67, 99} | set(range(100, 241, 10)) | {125, 216}))
"""The 82 node counts of the thesis's experiment (reconstructed; see the module docstring)."""

THESIS_SEEDS = 5
"""Runs per node count in the thesis (each with a different random initial state)."""

FIGURE13_COUNTS = (20, 67, 99, 180)
"""The single runs of figure 13 (deviation over runtime)."""

MAX_NODES = 1_000_000
MAX_SEEDS = 100_000
"""Largest node count ``parse_counts`` accepts (a typo guard, not a limit of the simulator)."""


def parse_counts(text: str) -> list[int]:
    """Node counts from ``thesis`` or a comma list of counts and half-open ranges ``a:b`` (``4:30,40,64``).

    Returns the sorted distinct counts. Each count must be an integer in ``[4, MAX_NODES]`` (the
    controller needs at least 4 nodes for valence 3).
    """
    text = str(text).strip()
    if text == "thesis":
        return list(THESIS_COUNTS)
    out: set[int] = set()
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        try:
            if ":" in part:
                a, b = (int(x) for x in part.split(":"))
                if b <= a:
                    raise ParamError(f"--counts range {part!r} is empty (write a:b with b > a; b is excluded)")
                if a < 4 or b - 1 > MAX_NODES:  # checked before the range is expanded
                    raise ParamError(f"--counts: node counts must be between 4 and {MAX_NODES} (got "
                                     f"{a if a < 4 else b - 1})")
                out.update(range(a, b))
            else:
                out.add(int(part))
        except ValueError:
            raise ParamError(f"--counts: {part!r} is not a count or a range a:b (e.g. thesis, 4:30,40,64)") from None
    if not out:
        raise ParamError("--counts is empty (e.g. thesis, or 4:30,40,64)")
    bad = [n for n in out if not 4 <= n <= MAX_NODES]
    if bad:
        raise ParamError(f"--counts: node counts must be between 4 and {MAX_NODES} (got {min(bad)})")
    return sorted(out)


def parse_seeds(text: str | int) -> list[int]:
    """Seeds from ``K`` (seeds 1..K, the thesis's ``5``) or a comma list ``1,3,7`` / range ``a:b``.

    A bare integer is a number of seeds; a list or range (containing ``,`` or ``:``) names them.
    """
    text = str(text).strip()
    if "," not in text and ":" not in text:
        try:
            k = int(text)
        except ValueError:
            raise ParamError(f"--seeds: {text!r} is not a number of seeds or a list 1,3,7") from None
        if k < 1:
            raise ParamError(f"--seeds must be at least 1 (got {k})")
        if k > MAX_SEEDS:
            raise ParamError(f"--seeds {k}: at most {MAX_SEEDS:,} seeds")
        return list(range(1, k + 1))
    out: set[int] = set()
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        try:
            if ":" in part:
                a, b = (int(x) for x in part.split(":"))
                if b - a > MAX_SEEDS:  # checked before the range is expanded
                    raise ParamError(f"--seeds range {part!r}: at most {MAX_SEEDS:,} seeds")
                out.update(range(a, b))
            else:
                out.add(int(part))
        except ValueError:
            raise ParamError(f"--seeds: {part!r} is not a seed or a range a:b") from None
    if not out or min(out) < 0:
        raise ParamError(f"--seeds {text!r}: give at least one seed, none negative")
    return sorted(out)
