"""Why a statement of the thesis differs here: the class of each difference and the experiment that shows it.

Classes (the report's "why" column):

* ``a``: caused by a rule or choice of this generator (the rule is named, and the statement agrees without it);
* ``b``: a parameter the thesis leaves open or states two ways (the range over which the verdict flips is given);
* ``c``: the thesis's own figures or text disagree with the statement (both are quoted);
* ``d``: unexplained (what was tried is said).

An explanation is a record of experiments, kept beside the statement it is about: the verdicts are computed by
:mod:`.statements` on every run, the report prints the explanation only where a verdict is "differs", and a
statement that differs with no entry here is reported as ``d``, "no experiment yet". The ablations cited live in
``docs/experiment/ablations/``, each reproducible from the command in its README.
"""

from __future__ import annotations

from dataclasses import dataclass

CLASSES = {
    "a": "a rule or choice of ours",
    "b": "a parameter the thesis leaves open",
    "c": "the thesis disagrees with itself",
    "d": "unexplained",
}


@dataclass(frozen=True)
class Explanation:
    kind: str
    """One of :data:`CLASSES`."""
    reason: str
    """What causes the difference, or what was tried."""
    evidence: str
    """The experiment (an ablation folder, a statement of this report, a passage of the thesis) that shows it."""

    def __post_init__(self):
        if self.kind not in CLASSES:
            raise ValueError(f"explanation class {self.kind!r}: expected one of {', '.join(CLASSES)}")

    def text(self) -> str:
        return f"({self.kind}) {self.reason} [{self.evidence}]"


DAMPING = ("ablations/damping_seed1: damping 0.95 against 0.99, one seed of the population, and the five-seed "
           "population at 0.99")
FCC = "ablations/fcc_orientation: FCC in close-packed layers, square layers and the cubic cell"
C_D = ("ablations/c_D_seed1: c_D 1.05, 1.15 and 1.25, one seed of the population, and the five-seed population "
       "at 1.05 and 1.25")
PCA = "ablations/pca: the valence PCA over fractions and node counts, from 4, 30 and 100 nodes"
GRAVITY = "ablations/gravity_step: the structural test's gravity step at 1e-5, 1e-4 and 1e-3 of the strut length"
CEILING = ("ablations/valence_max_seed1: the valence band's ceiling at 11, 12 and 14, one seed of the population, and "
           "the five-seed population at 11")
ITERATIONS = "ablations/structural_iterations: the structural test run 300, 1000 and 3000 iterations"
SIZES = ("ablations/reference_sizes: the references as whole lattices and the largest of at most N nodes for every "
         "count (the default), against the whole lattices only (no verdict moves)")
SPRINGS = ("ablations/spring_positions_seed1: springs and forces at the temporary positions x + v (the thesis's) and "
           "at the current ones x, one seed, and the five-seed population at the current ones (no verdict moves)")

EXPLANATIONS: dict[str, Explanation] = {
    "laman": Explanation(
        "c", "E > 3N-6 needs an average valence above 6 - 12/N, which the thesis's own small lattices do not "
        "have: it finds 8 nodes end as the cube (12 struts, 3N-6 = 18) and 27 nodes near the SCP lattice (average "
        "valence 4: 54 struts, 3N-6 = 75); the run states with E <= 3N-6 here are at small counts (the measured "
        "column lists them)",
        "statements 14 and 15 of this report; thesis Appendix I.9"),
    "valence_below_8": Explanation(
        "b", "the damping, which the thesis gives as 0.95 (Appendix I.3) and 0.99 (its pseudocode): over one seed "
        "the mean average valence above 100 nodes is 7.93 at 0.95 and 8.06 at 0.99, either side of 8; over five "
        "seeds 7.90 and 7.87, both below", DAMPING),
    "valence_between": Explanation(
        "d", "near the 75 % criterion at every setting tried (71-79 %), and short of it over five seeds at the "
        "thesis's band: the share of the counts with SCP < generated < FCC, HCP is 72 % at damping 0.95 and "
        "74.7 % (56 of 75) at 0.99, and 71 % with the springs at the current positions; over one seed the damping "
        "put it either side (73 % and 77 %), the band's ceiling at 11 and 12 gave 75 % and 76 %; over five seeds a "
        "ceiling of 11, below the thesis's 12, gives 79 % (it agrees there, and statements 13 and 15 then differ); "
        "with the whole reference lattices only, 65 %", f"{DAMPING}; {SPRINGS}; {CEILING}; {SIZES}"),
    "valence_log": Explanation(
        "d", "the fit a + b ln N keeps its sign (b > 0) but not R^2 >= 0.8: over one seed R^2 is 0.71 at damping "
        "0.95 and 0.51 at 0.99, 0.67 with the springs at the temporary positions and 0.40 at the current ones; the "
        "small counts end as whole lattices (the cube at 8, SCP at 27) whose valences jump", f"{DAMPING}; {SPRINGS}"),
    "high_valence_rare": Explanation(
        "d", "22-28 % of the nodes at valence 10-12 over one seed at c_D 1.05, 1.15 and 1.25 (22.1 % and 27.2 % "
        "over five seeds at 1.05 and 1.25), 23 % and 25 % at damping 0.95 and 0.99 (23.4 % over five seeds at "
        "0.99), 17 %, 23 % and 22 % with the band's ceiling at 11, 12 and 14 (17.3 % over five seeds at 11), and "
        "23 % and 24 % with the springs at the temporary and the current positions: neither a node's reach, the "
        "damping, the ceiling nor where the springs are taken is the cause", f"{C_D}; {DAMPING}; {CEILING}; {SPRINGS}"),
    "pca_axes": Explanation(
        "d", "half explained by the rows' normalisation, which the thesis does not give: over node counts per "
        "valence PC1 loads most on 8 (then 7), as the thesis says, at every range of counts; over fractions (the "
        "experiment's) on 3 and 4, the small lattices' valences; PC2 is 12 over node counts and over fractions "
        "never 5 alone (at the counts >= 100 it loads on 11 and 5 alike); no one choice gives both", PCA),
    "strain_between": Explanation(
        "d", "FCC's orientation explains most of it: HCP, SCP < generated < FCC holds at 1 % of the counts with "
        "FCC in close-packed layers (the default), at 68 % in square layers and 67 % as the cubic cell, short "
        "of 75 %; the damping moves it by a few points (3 % and 4 %, one seed), so do the springs' positions (0 % "
        "and 1 %); the gravity step, the test's iterations and the references' sizes not at all",
        f"{FCC}; {DAMPING}; {SPRINGS}; {GRAVITY}; {ITERATIONS}; {SIZES}"),
    "strain_per_node": Explanation(
        "d", "below all three references at 19-23 % of the counts with every FCC orientation, at both dampings, "
        "at 21 % and 25 % with the springs at the temporary and the current positions, and at every gravity step "
        "from 1e-5 to 1e-3 of the strut length and 300 to 3000 iterations of the test; 21 % against the whole "
        "reference lattices only", f"{FCC}; {DAMPING}; {SPRINGS}; {GRAVITY}; {ITERATIONS}; {SIZES}"),
    "reference_ratios": Explanation(
        "c", "FCC's compressed/tensioned ratio is a property of its orientation in the cube: 1.02 in "
        "close-packed layers, 1.68 in square layers, 2.00 as the cubic cell; the thesis's 1.75 fits a cubic "
        "orientation, but its 231 spheres in the 6 d cube (Appendix I.1) need close-packed layers (the cubic "
        "ones give 244 and 256): its two FCC figures cannot come from one orientation (the whole lattices alone give "
        "FCC 1.03)", f"{FCC}; thesis App. I.1; {SIZES}"),
    "ratio_between": Explanation(
        "b", "FCC's orientation, which the thesis does not give: the generated ratio lies between HCP's and "
        "FCC's at 0 % of the counts with close-packed layers, 43 % with square layers and 88 % with the "
        "cubic cell (0 % against the whole lattices only)", f"{FCC}; {SIZES}"),
    "nodes_most_correlated": Explanation(
        "d", "the thesis's own table does not give Nodes 6/8 either: counted from its values at |r| > 0.7 Nodes "
        "has 5/8, as five other measures have; here Strain has 4/8 and Nodes 3/8 at both dampings, both springs' "
        "positions, every gravity step and every length of the test tried",
        f"thesis figure 32 against its printed (k/8); statements.py THESIS_PRINTED_GOOD; {SPRINGS}; {GRAVITY}; "
        f"{ITERATIONS}"),
    "correlation_pattern": Explanation(
        "d", "26 of the 36 pairs fall on the thesis's side of |r| = 0.7 at damping 0.95 and 24 at 0.99 (one seed), "
        "short of 29, and 25 and 24 with the springs at the temporary and the current positions; the gravity step, "
        "which scales the strain and displacement columns, leaves it at 24 from 1e-5 to 1e-3, and so do 300 and "
        "3000 iterations of the test", f"{DAMPING}; {SPRINGS}; {GRAVITY}; {ITERATIONS}"),
}


NODE_COUNTS = ("ablations/node_counts: the five-seed population at another reconstruction of the thesis's 82 node "
               "counts (increments growing smoothly from 1 to 7 above 29), no verdict moves")
COUNTS_GIVE: dict[str, str] = {
    "laman": "at the other reconstruction of the node counts, 737 of 820",
    "valence_log": "at the other reconstruction of the node counts, R^2 = 0.525",
    "valence_between": "at the other reconstruction of the node counts, 72 % of 74",
    "high_valence_rare": "at the other reconstruction of the node counts, 24.4 %",
    "pca_axes": "at the other reconstruction of the node counts, PC1 on 3 and PC2 on 4 again",
    "strain_between": "at the other reconstruction of the node counts, 0 %",
    "strain_per_node": "at the other reconstruction of the node counts, 20 %",
    "reference_ratios": "the node counts do not enter it",
    "ratio_between": "at the other reconstruction of the node counts, 0 % of 79",
    "nodes_most_correlated": "at the other reconstruction of the node counts, Nodes 3/8 and Strain 4/8 again",
    "correlation_pattern": "at the other reconstruction of the node counts, 25 of 36",
}
"""What each differing statement gives at the other reconstruction of the node counts (``ablations/node_counts``),
added to its explanation."""
EXPLANATIONS = {k: Explanation(e.kind, f"{e.reason}; {COUNTS_GIVE[k]}", f"{e.evidence}; {NODE_COUNTS}")
                if k in COUNTS_GIVE else e for k, e in EXPLANATIONS.items()}


def why(key: str, verdict: str) -> str:
    """The report's "why" cell of a statement: its explanation where it differs, empty otherwise."""
    if verdict != "differs":
        return ""
    e = EXPLANATIONS.get(key)
    return e.text() if e is not None else "(d) no experiment yet"
