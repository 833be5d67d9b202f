"""Section 5 of the paper (Tables 3-6, Fig 19): the printed numbers against hand arithmetic, the
slips found, Table 6 read against eq 20 (checked with scipy's own Welch test), and Fig 19."""

from __future__ import annotations

import dataclasses
import math
from decimal import ROUND_HALF_UP, Decimal

import numpy as np
import pytest
from matplotlib.image import imread
from scipy import stats

from servo_sim.analysis import student_study as study

# Hand arithmetic on the printed values (paper, section 5).
SLIPS = {
    ("Table 4", "average difference", 3): (1.00, 4.63 - 3.65),  # 0.98
    ("Table 4", "mean difference", 2): (0.72, 2.47 - 1.72),  # 0.75
    ("Table 5", "mean difference", 1): (1.27, 3.97 - 2.75),  # 1.22
    # the % row follows the printed 0.72 (14.4 %), not 0.75 (15 %)
    ("Table 4", "mean difference (%)", 2): (14, 100 * (2.47 - 1.72) / 5),
}
WITHIN_ROUNDING = {
    ("Table 3", "mean difference", 3): (0.51, 4.06 - 3.56),  # 0.50
    ("Table 4", "mean difference", 1): (0.64, 3.84 - 3.19),  # 0.65
}


def _checks() -> dict[tuple[str, str, int], study.Check]:
    return {(c.table, c.row, c.question): c for c in study.arithmetic_checks()}


def test_every_difference_is_recomputed_from_the_printed_averages_and_means() -> None:
    checks = _checks()
    assert len(checks) == 3 * 2 * 2 * 3  # years x (average, mean) x (difference, %) x questions
    for t in study.TABLES:
        for kind in ("average", "mean"):
            ode, bond = getattr(t, f"ode_{kind}"), getattr(t, f"bond_graph_{kind}")
            for q in (1, 2, 3):
                c = checks[(t.table, f"{kind} difference", q)]
                assert c.recomputed == pytest.approx(bond[q - 1] - ode[q - 1], abs=1e-9)
                p = checks[(t.table, f"{kind} difference (%)", q)]
                assert p.recomputed == pytest.approx(20.0 * (bond[q - 1] - ode[q - 1]), abs=1e-9)


def test_the_slips_are_found_and_rounding_is_not_called_one() -> None:
    checks = _checks()
    for key, (printed, exact) in {**SLIPS, **WITHIN_ROUNDING}.items():
        assert checks[key].printed == printed
        assert checks[key].recomputed == pytest.approx(exact, abs=1e-9)
    assert {(c.table, c.row, c.question) for c in study.slips()} == set(SLIPS)
    for key in WITHIN_ROUNDING:
        assert checks[key].consistent
    # Taken as right, a slip would differ from its own inputs' difference by more than rounding.
    for key, (printed, exact) in SLIPS.items():
        if not key[1].endswith("(%)"):
            assert abs(printed - exact) > study.ROUNDING + 1e-9


@pytest.mark.parametrize("error, caught", [(0.02, True), (0.01, False), (-0.03, True)])
def test_a_misprinted_difference_is_caught_beyond_rounding_only(error, caught, monkeypatch) -> None:
    t = study.TABLES[0]
    wrong = (round(t.average_difference[0] + error, 2), *t.average_difference[1:])
    tables = (dataclasses.replace(t, average_difference=wrong), *study.TABLES[1:])
    monkeypatch.setattr(study, "TABLES", tables)
    found = {(c.table, c.row, c.question) for c in study.slips()}
    assert (("Table 3", "average difference", 1) in found) is caught


def test_the_percent_rows_are_shares_of_the_top_grade_not_of_the_ode_average() -> None:
    for c in study.arithmetic_checks():
        if c.row.endswith("(%)") and c.consistent:
            assert abs(c.printed - c.recomputed) <= 0.5 + 20 * study.ROUNDING
    year1 = study.relative_to_ode(study.TABLES[0])
    assert year1 == pytest.approx((100 * 0.81 / 3.57, 100 * 1.29 / 3.57, 100 * 0.29 / 3.95))
    assert round(year1[0]) != study.TABLES[0].average_percent[0]  # 23 %, printed 16 %


def test_averages_that_no_class_of_that_size_can_have() -> None:
    # 38 whole grades sum to an integer: 120/38 = 3.1579, 121/38 = 3.1842, so never 3.17
    assert not study.possible_average(3.17, 38)
    assert study.possible_average(3.16, 38) and study.possible_average(3.18, 38)
    assert study.possible_average(3.57, 21)  # 75/21 = 3.5714
    assert not study.possible_average(0.99, 21)  # below the lowest grade
    found = {(g.table, g.row, g.question) for g in study.impossible_averages()}
    assert ("Table 4", "ode average", 1) in found and ("Table 4", "ode average", 3) in found
    averages = {k for k in found if "average" in k[1]}
    assert averages == {("Table 4", "ode average", 1), ("Table 4", "ode average", 3)}
    # every printed average and "mean" against a brute force over the sums of n grades 1..5
    for t in study.TABLES:
        n = t.students
        for row in ("ode_average", "bond_graph_average", "ode_mean", "bond_graph_mean"):
            for q, value in enumerate(getattr(t, row), start=1):
                possible = any(
                    (Decimal(s) / Decimal(n)).quantize(Decimal("0.01"), ROUND_HALF_UP)
                    == Decimal(str(value))
                    for s in range(n, 5 * n + 1)
                )
                assert possible == ((t.table, row.replace("_", " "), q) not in found)


def test_table6_cannot_hold_t_values_and_reads_as_p_values() -> None:
    readings = study.table6_readings()
    assert len(readings) == 9
    for r in readings:
        t = next(x for x in study.TABLES if x.year == r.year)
        q = r.question - 1
        d = t.bond_graph_average[q] - t.ode_average[q]
        # the largest SD of grades 1..5: half the class at 1, half at 5
        grades = np.array([1] * (t.students // 2) + [5] * (t.students - t.students // 2))
        s_max = max(grades.std(ddof=1), 2.0 * math.sqrt(t.students / (t.students - 1)))
        assert r.smallest_t == pytest.approx(d / math.sqrt(2 * s_max**2 / t.students), rel=1e-12)
        assert abs(r.printed) < r.smallest_t  # no SD makes eq 20 that small
        # read as a p-value: scipy's Welch test from the statistics gives it back
        got = stats.ttest_ind_from_stats(
            t.bond_graph_average[q], r.implied_sd, t.students,
            t.ode_average[q], r.implied_sd, t.students, equal_var=False,
        )  # fmt: skip
        assert got.pvalue == pytest.approx(r.printed, rel=1e-6)
        assert 0.5 < r.implied_sd < 2.0
    assert [(r.year, r.question) for r in readings if not r.significant] == [(1, 3)]


def test_fig19_draws_every_printed_value(tmp_path) -> None:
    path = tmp_path / "fig19_student_results.png"
    result = study.plot_fig19(path)
    image = imread(path)
    assert (image[..., :3] < 0.9).mean() > 0.05
    for t in study.TABLES:
        bars = result.axes_data[f"year {t.year}"]
        for row in ("ode_average", "bond_graph_average", "ode_mean", "bond_graph_mean"):
            np.testing.assert_array_equal(bars[row].y, getattr(t, row))


def test_the_report_states_the_slips_and_what_cannot_be_recomputed() -> None:
    text = "\n".join(study.report_section())
    assert "(fig19_student_results.png)" in text
    assert text.count("**no: slip**") == len(SLIPS)
    assert "4.63 - 3.65 = 0.98" in text and "2.47 - 1.72 = 0.75" in text
    assert "3.97 - 2.75 = 1.22" in text
    assert "are p-values" in text
    assert "cannot be recomputed" in text and "paired" in text
