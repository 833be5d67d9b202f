"""Section 5 of the paper (Tables 3-6, Fig 19, eq 20): its printed numbers, recomputed.

The paper prints no raw grades, so only its own arithmetic can be checked: the differences and
percentage rows of Tables 3-5, whether the averages are possible for the printed class sizes,
whether Table 6's "t values" can be t statistics at all, and the text's statements about them.
What needs the standard deviations it does not print (eq 20's t, a paired test) is said to be
so, not guessed. The values are typed in from section 5 of ../shared/reference/
paper-bond-graph-pid-smc.txt (a text copy without page numbers); the table each comes from is
named next to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

#: Grades run from 1 (fail) to 5 (excellent), whole numbers (section 5).
GRADE_MIN, GRADE_MAX = 1, 5
#: Two printed values, each rounded to 0.01, differ from their exact difference by < 0.01.
ROUNDING = 0.01
#: The significance level the paper chooses (section 5, after Table 6).
ALPHA = 0.05
QUESTIONS = (1, 2, 3)

Row = tuple[float, float, float]


@dataclass(frozen=True)
class YearTable:
    """One year's test result as printed: rows of Tables 3-5, one value per question."""

    year: int
    table: str
    students: int
    ode_average: Row
    bond_graph_average: Row
    ode_mean: Row
    bond_graph_mean: Row
    average_difference: Row
    mean_difference: Row
    average_percent: Row
    mean_percent: Row


#: Tables 3, 4 and 5 as printed (class sizes from the text before each table).
TABLES: tuple[YearTable, ...] = (
    YearTable(
        1, "Table 3", 21,
        ode_average=(3.57, 3.57, 3.95), bond_graph_average=(4.38, 4.86, 4.24),
        ode_mean=(3.28, 3.35, 3.56), bond_graph_mean=(4.31, 4.83, 4.06),
        average_difference=(0.81, 1.29, 0.29), mean_difference=(1.03, 1.48, 0.51),
        average_percent=(16, 26, 6), mean_percent=(21, 30, 10),
    ),
    YearTable(
        2, "Table 4", 38,
        ode_average=(3.17, 2.21, 3.65), bond_graph_average=(4.26, 3.03, 4.63),
        ode_mean=(3.19, 1.72, 3.14), bond_graph_mean=(3.84, 2.47, 4.35),
        average_difference=(1.09, 0.82, 1.00), mean_difference=(0.64, 0.72, 1.21),
        average_percent=(22, 16, 20), mean_percent=(13, 14, 24),
    ),
    YearTable(
        3, "Table 5", 37,
        ode_average=(3.14, 1.70, 1.65), bond_graph_average=(4.41, 3.65, 3.30),
        ode_mean=(2.75, 1.49, 1.39), bond_graph_mean=(3.97, 3.15, 2.65),
        average_difference=(1.27, 1.95, 1.65), mean_difference=(1.27, 1.66, 1.26),
        average_percent=(25, 39, 33), mean_percent=(24, 33, 25),
    ),
)  # fmt: skip

#: Table 6, "t value of three questions among three years", by year.
TABLE6: dict[int, Row] = {
    1: (0.00930, 0.00001, 0.26690),
    2: (0.00266, 0.00008, 0.00004),
    3: (0.0000004, 0.00000058, 0.0000025),
}


@dataclass(frozen=True)
class Check:
    """One printed number next to the same number recomputed from the paper's other numbers."""

    table: str
    row: str
    question: int
    printed: float
    recomputed: float
    #: Whether rounding of the inputs can explain the gap (the printed value is then not a slip).
    consistent: bool
    note: str = ""


def _difference_checks(t: YearTable, kind: str) -> list[Check]:
    ode, bond = getattr(t, f"ode_{kind}"), getattr(t, f"bond_graph_{kind}")
    printed = getattr(t, f"{kind}_difference")
    checks = []
    for q, o, b, p in zip(QUESTIONS, ode, bond, printed, strict=True):
        exact = round(b - o, 2)
        checks.append(
            Check(
                t.table,
                f"{kind} difference",
                q,
                p,
                exact,
                abs(exact - p) <= ROUNDING + 1e-9,
                f"{b:.2f} - {o:.2f} = {exact:.2f}",
            )
        )
    return checks


def _percent_range(difference: float) -> tuple[int, int]:
    """The whole percentages of the 5-point scale a difference printed as ``difference`` (each
    of its two inputs rounded to 0.01) can round to."""
    low = 100.0 * (difference - ROUNDING) / GRADE_MAX
    high = 100.0 * (difference + ROUNDING) / GRADE_MAX
    return math.floor(low + 0.5), math.floor(high + 0.5)


def _percent_checks(t: YearTable, kind: str) -> list[Check]:
    """The % rows are the difference as a share of the top grade 5 (the text's "compared to
    the control group ODE average" would divide by the ODE average instead)."""
    ode, bond = getattr(t, f"ode_{kind}"), getattr(t, f"bond_graph_{kind}")
    printed = getattr(t, f"{kind}_percent")
    printed_diff = getattr(t, f"{kind}_difference")
    checks = []
    for q, o, b, p, d in zip(QUESTIONS, ode, bond, printed, printed_diff, strict=True):
        exact = round(b - o, 2)
        low, high = _percent_range(exact)
        ok = low <= p <= high
        note = f"100 ({exact:.2f})/5 = {100 * exact / GRADE_MAX:.1f} %"
        if not ok and _percent_range(d)[0] <= p <= _percent_range(d)[1]:
            note += f"; the printed {p:.0f} % follows the printed difference {d:.2f}"
        checks.append(Check(t.table, f"{kind} difference (%)", q, p, 100 * exact / 5, ok, note))
    return checks


def arithmetic_checks() -> list[Check]:
    """Every difference and percentage of Tables 3-5 against the tables' own averages/means."""
    found: list[Check] = []
    for t in TABLES:
        for kind in ("average", "mean"):
            found += _difference_checks(t, kind)
        for kind in ("average", "mean"):
            found += _percent_checks(t, kind)
    return found


def slips() -> list[Check]:
    """The printed numbers no rounding explains."""
    return [c for c in arithmetic_checks() if not c.consistent]


def relative_to_ode(t: YearTable) -> Row:
    """The bond graph's gain in % of the ODE average, the text's reading of the % rows."""
    a = [100.0 * (b - o) / o for o, b in zip(t.ode_average, t.bond_graph_average, strict=True)]
    return a[0], a[1], a[2]


def possible_average(value: float, n: int) -> bool:
    """Whether ``value`` (printed to 0.01) is the average of ``n`` whole grades in 1..5: some
    sum s in [n, 5 n] with |s/n - value| <= 0.005 (the "GRIM" granularity test)."""
    s = round(value * n)
    return any(
        GRADE_MIN * n <= k <= GRADE_MAX * n and abs(k / n - value) <= 0.005 + 1e-9
        for k in (s - 1, s, s + 1)
    )


@dataclass(frozen=True)
class Granularity:
    """A printed average or mean that ``n`` whole grades cannot give."""

    table: str
    row: str
    question: int
    value: float
    students: int
    nearest: tuple[float, float]


def impossible_averages() -> list[Granularity]:
    """Printed averages and means that no ``n`` whole grades can give (n as printed)."""
    found = []
    for t in TABLES:
        n = t.students
        for row in ("ode_average", "bond_graph_average", "ode_mean", "bond_graph_mean"):
            for q, v in zip(QUESTIONS, getattr(t, row), strict=True):
                if not possible_average(v, n):
                    k = math.floor(v * n)
                    found.append(
                        Granularity(t.table, row.replace("_", " "), q, v, n, (k / n, (k + 1) / n))
                    )
    return found


def max_sample_sd(n: int) -> float:
    """The largest sample standard deviation (n - 1 denominator) of n grades in 1..5: half at
    each end, (GRADE_MAX - GRADE_MIN)/2 sqrt(n/(n - 1)) (an upper bound for odd n)."""
    return 0.5 * (GRADE_MAX - GRADE_MIN) * math.sqrt(n / (n - 1))


def smallest_t(difference: float, n: int) -> float:
    """The smallest |t| eq 20 can give for this difference of means, with any standard
    deviations a 1..5 scale allows (both at their largest), n students each way."""
    s = max_sample_sd(n)
    return abs(difference) / math.sqrt(2.0 * s * s / n)


def welch_p(difference: float, sd: float, n: int) -> float:
    """Two-sided p of eq 20 (Welch's unpaired t) with both samples of size n and SD ``sd``;
    with equal SDs and sizes, Welch's degrees of freedom are 2 (n - 1)."""
    from scipy import stats

    t = abs(difference) / (sd * math.sqrt(2.0 / n))
    return float(2.0 * stats.t.sf(t, 2 * (n - 1)))


def implied_sd(p: float, difference: float, n: int) -> float:
    """The common SD of both samples for which eq 20's two-sided p equals ``p``: how spread
    the grades must have been, were Table 6 the p-values of these differences."""
    from scipy.optimize import brentq

    return float(brentq(lambda s: welch_p(difference, s, n) - p, 1e-6, 100.0, xtol=1e-12))


@dataclass(frozen=True)
class Table6Reading:
    """One Table 6 value read as a t statistic and as a p-value."""

    year: int
    question: int
    printed: float
    smallest_t: float
    implied_sd: float
    significant: bool


def table6_readings() -> list[Table6Reading]:
    """Table 6's values beside the smallest t eq 20 allows and the SD a p-value reading implies
    (with the averages' differences, as Table 3-5's "average" rows are the arithmetic ones)."""
    out = []
    for t in TABLES:
        n = t.students
        for q, p, o, b in zip(QUESTIONS, TABLE6[t.year], t.ode_average, t.bond_graph_average,
                              strict=True):  # fmt: skip
            d = b - o
            out.append(
                Table6Reading(t.year, q, p, smallest_t(d, n), implied_sd(p, d, n), p < ALPHA)
            )
    return out


def growth_by_question(kind: str = "average") -> dict[int, list[float]]:
    """Question -> the recomputed bond graph - ODE difference in years 1, 2, 3."""
    return {
        q: [
            round(getattr(t, f"bond_graph_{kind}")[q - 1] - getattr(t, f"ode_{kind}")[q - 1], 2)
            for t in TABLES
        ]
        for q in QUESTIONS
    }


def plot_fig19(path: Path):
    """Fig 19 from Tables 3-5: per year, each question's ODE and bond-graph average (solid) and
    "mean" (hatched), on the 1-5 grade scale; returns a :class:`~servo_sim.analysis.plots.
    PlotResult` whose ``axes_data[f"year {y}"]`` holds each bar series (x = question)."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from servo_sim.analysis.plots import DPI, Line, PlotResult

    fig = Figure(figsize=(12.0, 4.5), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(TABLES), sharey=True)
    result = PlotResult(path=Path(path))
    series = (
        ("ODE average", "ode_average", "C0", None),
        ("bond graph average", "bond_graph_average", "C1", None),
        ('ODE "mean"', "ode_mean", "C0", "//"),
        ('bond graph "mean"', "bond_graph_mean", "C1", "//"),
    )
    x = np.array(QUESTIONS, dtype=float)
    width = 0.2
    for ax, t in zip(axes, TABLES, strict=True):
        key = f"year {t.year}"
        result.axes_data[key] = {}
        for i, (label, row, colour, hatch) in enumerate(series):
            y = np.array(getattr(t, row))
            ax.bar(
                x + (i - 1.5) * width,
                y,
                width,
                color=colour,
                alpha=0.45 if hatch else 0.9,
                hatch=hatch,
                edgecolor=colour,
                label=label,
            )
            result.axes_data[key][row] = Line(x, y, label)
        ax.set_title(f"Year {t.year} ({t.table}, n = {t.students})")
        ax.set_xticks(x, [f"Q{q}" for q in QUESTIONS])
        ax.set_xlabel("question")
        ax.set_ylim(0.0, GRADE_MAX + 0.3)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("grade (1 = fail ... 5 = excellent)")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=len(series), fontsize=8)
    fig.suptitle("Fig 19 redrawn from Tables 3-5: ODE method against bond graph, three years")
    fig.savefig(path)
    return result


def _values(c: Check) -> tuple[str, str]:
    """A check's printed and recomputed values as text (percentages with their unit)."""
    if c.row.endswith("(%)"):
        return f"{c.printed:.0f} %", f"{c.recomputed:.1f} %"
    return f"{c.printed:.2f}", f"{c.recomputed:.2f}"


def report_section() -> list[str]:
    """REPORT.md's section 5: the figure, the recomputed arithmetic with the slips, and what the
    printed numbers cannot decide."""
    lines = [
        "",
        "## Section 5: the students' test results (Tables 3-6, Fig 19, eq 20)",
        "",
        "![fig19_student_results.png](fig19_student_results.png)",
        "",
        "Drawn from the printed Tables 3-5 (no raw grades are published; the values are typed "
        "in `servo_sim/analysis/student_study.py`). Only the paper's own arithmetic can be "
        "recomputed. A printed difference counts as a slip when it is more than 0.01 off the "
        "difference of the two printed values (each rounded to 0.01, so rounding explains "
        "up to 0.01).",
        "",
        "| table | row | question | printed | recomputed | rounding explains it | from |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c in arithmetic_checks():
        printed, recomputed = _values(c)
        lines.append(
            f"| {c.table} | {c.row} | Q{c.question} | {printed} | {recomputed} | "
            f"{'yes' if c.consistent else '**no: slip**'} | {c.note} |"
        )
    found = slips()
    lines += [
        "",
        f"Slips ({len(found)}): "
        + "; ".join(
            f"{c.table} Q{c.question} {c.row}: printed {_values(c)[0]}, recomputed "
            f"{_values(c)[1]} ({c.note})"
            for c in found
        )
        + ".",
        "",
        "The % rows are the difference as a share of the top grade 5 (every printed % "
        "matches that to rounding, the slips aside), not of the ODE average as the text says "
        '("increased by 16%, 26%, and 6% ... when compared to the control group ODE '
        "average\"). Relative to the ODE average the bond graph's gains are "
        + "; ".join(
            f"year {t.year}: " + ", ".join(f"{v:.0f} %" for v in relative_to_ode(t)) for t in TABLES
        )
        + ".",
    ]
    grim = impossible_averages()
    averages = [g for g in grim if "average" in g.row]
    means = [g for g in grim if "mean" in g.row]
    lines += [
        "",
        f"Class sizes: an average of n whole grades is a multiple of 1/n. With the printed n "
        f"(21, 38, 37) {len(averages)} of 18 printed averages cannot be one "
        + (
            "("
            + ", ".join(
                f"{g.table} {g.row} Q{g.question} = {g.value:.2f}, n = {g.students}: "
                f"{g.nearest[0]:.4f} or {g.nearest[1]:.4f}"
                for g in averages
            )
            + ")"
            if averages
            else ""
        )
        + f', and {len(means)} of 18 "means" cannot: the "mean" rows are not arithmetic '
        "means of the printed classes' grades, and the paper does not say what they are "
        '(so eq 20\'s "mean" is undefined too). Either some grades were not whole numbers or '
        "not every student answered every question; the tables cannot tell which.",
    ]
    growth = growth_by_question()
    steady = [q for q, d in growth.items() if d[0] < d[1] < d[2]]
    lines += [
        "",
        '"The sample of students has grown, and the disparity between the bond graph and the '
        f'ODE has grown steadily each year": the classes were 21, 38 and 37 students (the '
        f"third is smaller), and the average difference grew every year for question(s) "
        f"{', '.join(f'Q{q}' for q in steady) or 'none'} only ("
        + "; ".join(f"Q{q}: " + " -> ".join(f"{v:.2f}" for v in d) for q, d in growth.items())
        + ").",
    ]
    readings = table6_readings()
    below = [r for r in readings if abs(r.printed) < r.smallest_t]
    sds = [r.implied_sd for r in readings]
    not_significant = [r for r in readings if not r.significant]
    lines += [
        "",
        "### Table 6 and eq 20",
        "",
        f'* **Table 6\'s "t values" are p-values.** All nine lie between '
        f"{min(r.printed for r in readings):.1e} and {max(r.printed for r in readings):.4g}. "
        f"Eq 20 cannot give a t that small: even with the largest standard deviation grades "
        f"1-5 allow (half the class at each end, {max_sample_sd(21):.2f} for n = 21), each "
        f"printed difference gives |t| >= {min(r.smallest_t for r in readings):.2f} to "
        f"{max(r.smallest_t for r in readings):.2f}, and {len(below)} of the 9 printed values "
        f"are below the smallest t of their cell. The paper also reads them against the "
        f"{ALPHA:g} significance level, as one reads a p-value (a t of 0.0093 would say the "
        f"two methods scored alike). Read as "
        f"two-sided p-values of eq 20 on the average differences, they imply standard "
        f"deviations of {min(sds):.2f}-{max(sds):.2f} grades, plausible on a 1-5 scale.",
        "* Read so, "
        + (
            ", ".join(f"year {r.year} Q{r.question} (p = {r.printed:g})" for r in not_significant)
            + f" is not significant at {ALPHA:g}, against the text's \"the bond graph "
            'solution and the ODE solution have a significant difference"; '
            if not_significant
            else "all nine are significant; "
        )
        + f"with nine tests a Bonferroni level of {ALPHA / 9:.4f} also leaves out "
        + ", ".join(
            f"year {r.year} Q{r.question} (p = {r.printed:g})"
            for r in readings
            if ALPHA / 9 <= r.printed < ALPHA
        )
        + ".",
        "* **The t-test cannot be recomputed.** Eq 20 (Welch's unpaired t, "
        "(x_1 - x_2)/sqrt(s_1^2/n_1 + s_2^2/n_2)) needs the two standard deviations, and its "
        "degrees of freedom need them too; the paper prints neither, nor the grades.",
        '* **A paired test would fit the design.** "The same students using different '
        'methods for the same problems": each student gives a pair of grades, so the paired t '
        "on the per-student differences (their mean over their SD/sqrt(n)) is the test; "
        "eq 20 treats the two sets as independent samples. The paired test needs the SD of "
        "the differences, which is not printed either, so which way it would move the "
        "p-values is not known.",
    ]
    return lines
