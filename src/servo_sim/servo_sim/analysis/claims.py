"""The paper's claims as quantitative criteria on recorded tables (pure numpy, no ROS).

Each function states one claim, the criterion that decides it (written into REPORT.md next to
it) and what was measured. A criterion must be able to fail: ``tests/test_claims.py`` runs
every one on a configuration where its claim is false (the 1 kHz sign(s) drive for Figs 17/18,
a reversed sweep, a swapped pair, a changed parameter) and checks that it says so.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from servo_sim.analysis.metrics import compute_metrics

Table = Mapping[str, np.ndarray]

#: Thresholds of the criteria, in SI units; REPORT.md prints them with each claim.
TRACKING_TOLERANCE = 1e-3  # rad, Fig 14 after 2 s
SETTLE_FROM = 2.0  # s, start of the "after the transient" window
CONTINUOUS_OVERSHOOT_TOLERANCE = 0.3  # percentage points, Fig 10 against the continuous loop
SLIDING_BAND = 0.01  # rad/s: |s| on the surface, Fig 13 (the sign(s) chatter is ~1e-3)
SLIDING_RATE_TOLERANCE = 0.1  # Fig 13: decay rate of e within 10 % of c
MOTOR_REACH_BAND, MOTOR_REACH_TIME = 0.05, 1.0  # rad, s: Fig 17 "in a very short period"
MOTOR_POSITION_TOLERANCE = 0.01  # rad, Fig 17 after 2 s (1 % of the sine's amplitude)
SPEED_RMS_MAX = 0.02  # rad/s, Fig 17 "no oscillation": 2 % of the reference speed amplitude
SPEED_RIPPLE_MAX = 0.1  # rad/s^2: total variation of omega - omega_d per second
SMALL_U_FRACTION = 0.5  # Fig 18 "small control signal": max |u| <= this times V_max
LIMIT_TIME_FRACTION = 0.01  # ... and at a limit at most this fraction of the run
CHATTER_LIMIT_FRACTION = 0.5  # digital rates: chatter clipped less than this is named


@dataclass
class Claim:
    """One statement (of the paper, or ours when marked), its criterion and what was measured."""

    figure: str
    claim: str
    holds: bool
    measured: str
    criterion: str = ""
    #: a plausible wrong reproduction on which the criterion says false (tests/test_claims.py)
    false_on: str = ""


def _after(table: Table, t0: float) -> np.ndarray:
    return np.asarray(table["t"]) >= t0


def _max_abs(values: np.ndarray, mask: np.ndarray) -> float:
    return float(np.nanmax(np.abs(values[mask])))


def position_error(table: Table) -> np.ndarray:
    """theta - theta_d (rad)."""
    return np.asarray(table["theta"]) - np.asarray(table["theta_ref"])


def speed_error(table: Table) -> np.ndarray:
    """omega - omega_d (rad/s)."""
    return np.asarray(table["omega"]) - np.asarray(table["omega_ref"])


def rms_after(values: np.ndarray, table: Table, t0: float) -> float:
    """Root mean square of ``values`` over the samples at t >= t0."""
    return float(np.sqrt(np.nanmean(values[_after(table, t0)] ** 2)))


def ripple_after(values: np.ndarray, table: Table, t0: float) -> float:
    """Total variation of ``values`` per second over t >= t0 (units of values per s)."""
    mask = _after(table, t0)
    t = np.asarray(table["t"])[mask]
    return float(np.nansum(np.abs(np.diff(values[mask]))) / (t[-1] - t[0]))


def increasing(values: Sequence[float]) -> bool:
    """Strictly increasing."""
    return all(b > a for a, b in itertools.pairwise(values))


def overshoot_increases(ki: Sequence[float], overshoot: Sequence[float]) -> Claim:
    """Fig 10: overshoot grows with k_i (the runs in the order of increasing k_i)."""
    order = np.argsort(ki)
    ki = [ki[i] for i in order]
    overshoot = [overshoot[i] for i in order]
    return Claim(
        "Fig 10",
        "The overshoot of the step response increases with k_i (k_p = 1, k_d = 0.01).",
        increasing(overshoot),
        ", ".join(f"k_i = {k:g}: {o:.2f} %" for k, o in zip(ki, overshoot, strict=True)),
        "overshoot (python-control step_info) strictly increasing in k_i",
        false_on="overdamped gains k_i = 10, 20, 40 (no overshoot to increase)",
    )


def overshoot_matches_continuous(
    ki: Sequence[float], overshoot: Sequence[float], continuous: Sequence[float]
) -> Claim:
    """Fig 10 at the paper's setting: each sampled overshoot within 0.3 points of the
    continuous closed loop's (the paper's methods are continuous simulations from rest)."""
    gaps = [abs(o - c) for o, c in zip(overshoot, continuous, strict=True)]
    return Claim(
        "Fig 10",
        "The two methods (continuous simulations from rest) give these overshoots: the run "
        "reproduces the continuous loop.",
        max(gaps) <= CONTINUOUS_OVERSHOOT_TOLERANCE,
        ", ".join(
            f"k_i = {k:g}: {o:.2f} % vs {c:.2f} %"
            for k, o, c in zip(ki, overshoot, continuous, strict=True)
        ),
        f"|overshoot - continuous overshoot (python-control)| <= "
        f"{CONTINUOUS_OVERSHOOT_TOLERANCE:g} points for every k_i",
        false_on="the 1 kHz drive with the filter charged (pid_speed_ki_sweep.yaml)",
    )


def trajectories_converge(tables: Sequence[Table]) -> Claim:
    """Fig 11: every (e, e') trajectory ends at the origin."""
    final_e = max(abs(float(t["error"][-1])) for t in tables)
    final_de = max(abs(float(t["error_rate"][-1])) for t in tables)
    return Claim(
        "Fig 11",
        "All e / e-dot trajectories converge to the origin.",
        final_e < 1e-3 and final_de < 1e-2,
        f"largest final |e| = {final_e:.2e} V, |e'| = {final_de:.2e} V/s",
        "final |e| < 1e-3 V and |e'| < 1e-2 V/s in every run",
        false_on="k_i = 0 (P + D: e settles at 1/(1 + k_p k_t G(0)))",
    )


def position_error_increases(ki: Sequence[float], tables: Sequence[Table]) -> Claim:
    """Fig 11, the paper's words read literally: "the position error increases with k_i". For
    the speed step the ideal angle is theta_d = integral of omega_d; the position error at the end
    of the run is theta_d - theta. (Read as e's overshoot past zero it would only restate Fig 10's
    overshoot, so that re-reading is not a claim of its own.)"""
    order = np.argsort(ki)
    lags = []
    for i in order:
        t = np.asarray(tables[i]["t"], dtype=float)
        w_ref = np.asarray(tables[i]["omega_ref"], dtype=float)
        theta_d = float(np.sum(np.diff(t) * 0.5 * (w_ref[1:] + w_ref[:-1])))
        lags.append(theta_d - float(np.asarray(tables[i]["theta"], dtype=float)[-1]))
    sorted_ki = [ki[i] for i in order]
    return Claim(
        "Fig 11",
        "The position error increases with k_i (read literally: the angle lag theta_d - theta "
        "of the speed step at the end of the run).",
        increasing(lags),
        ", ".join(f"k_i = {k:g}: {x * 1e3:.2f} mrad" for k, x in zip(sorted_ki, lags, strict=True)),
        "theta_d - theta at the last sample (theta_d = integral of omega_d) strictly increasing "
        "in k_i",
        false_on="the paper's own sweep: the lag falls with k_i (it holds ordered by -k_i)",
    )


def smc_worse_than_arsmc(smc: Table, arsmc: Table) -> Claim:
    """Fig 13 vs 14: the simple SMC tracks worse, in position and in speed."""
    e_smc = _max_abs(position_error(smc), _after(smc, SETTLE_FROM))
    e_arsmc = _max_abs(position_error(arsmc), _after(arsmc, SETTLE_FROM))
    w_smc = _max_abs(speed_error(smc), _after(smc, SETTLE_FROM))
    w_arsmc = _max_abs(speed_error(arsmc), _after(arsmc, SETTLE_FROM))
    return Claim(
        "Fig 13",
        "The simple SMC tracks sin t unsatisfactorily, speed especially, even from "
        "the right initial speed (it is worse than the ARSMC of Fig 14).",
        e_smc > e_arsmc and w_smc > w_arsmc,
        f"max |e| after 2 s: SMC {e_smc:.3g} rad vs ARSMC {e_arsmc:.3g} rad; speed error "
        f"SMC {w_smc:.3g} vs ARSMC {w_arsmc:.3g} rad/s",
        "after 2 s, max |theta - theta_d| and max |omega - omega_d| both larger for the SMC",
        false_on="the two laws swapped",
    )


def sliding_decay(table: Table, c: float) -> Claim:
    """Fig 13: once on the surface s = c e + e' = 0 the error follows e' = -c e. The reaching time
    is the first sample with |s| <= SLIDING_BAND; the decay rate is the least-squares slope of
    ln|e| over the next 3/c seconds (where e is still far above the chattering floor)."""
    t = np.asarray(table["t"], dtype=float)
    e = np.abs(position_error(table))
    s = np.abs(np.asarray(table["sliding_surface"], dtype=float))
    on = np.flatnonzero(s <= SLIDING_BAND)
    if not len(on):
        return Claim("Fig 13", SLIDING_CLAIM, False, "never reaches |s| <= "
                     f"{SLIDING_BAND:g} rad/s", _sliding_criterion())
    reach = float(t[on[0]])
    window = (t >= reach) & (t <= reach + 3.0 / c) & (e > 0.0)
    rate = -float(np.polyfit(t[window], np.log(e[window]), 1)[0])
    return Claim(
        "Fig 13",
        SLIDING_CLAIM,
        abs(rate - c) <= SLIDING_RATE_TOLERANCE * c,
        f"reaches |s| <= {SLIDING_BAND:g} rad/s at t = {reach:.3f} s; then |e| decays at "
        f"{rate:.3f} 1/s (c = {c:g} 1/s, {100 * (rate / c - 1):+.1f} %)",
        _sliding_criterion(),
        false_on="a surface slope c = 1, or no switching (k = 0)",
    )


SLIDING_CLAIM = (
    "The simple SMC reaches the sliding surface and then the error follows the surface's "
    "dynamics e' = -c e (c = 0.5): slow tracking by design."
)


def _sliding_criterion() -> str:
    return (
        f"after the first |s| <= {SLIDING_BAND:g} rad/s, the fitted decay rate of |e| over 3/c s "
        f"within {SLIDING_RATE_TOLERANCE:.0%} of the paper's c"
    )


def arsmc_tracks(table: Table) -> Claim:
    """Fig 14: the ARSMC tracks within 1e-3 rad after the transient."""
    error = _max_abs(position_error(table), _after(table, SETTLE_FROM))
    return Claim(
        "Fig 14",
        "The ARSMC tracks position and speed well.",
        error < TRACKING_TOLERANCE,
        f"max |e| after 2 s = {error:.3g} rad",
        f"max |theta - theta_d| after {SETTLE_FROM:g} s < {TRACKING_TOLERANCE:g} rad",
        false_on="the simple SMC of Fig 13",
    )


def projection_bounds(
    table: Table, gains: Mapping[str, Any], printed: Table, unprojected: Table
) -> Claim:
    """Fig 15: "u can be limited by the adaptive law". The same law runs three ways: with the
    projection and its clip (the figure), with eq 19 as printed (no clip) and with no projection
    (eq 18 alone); the claim holds when only the clipped one keeps J_hat within its bounds and it
    has the smallest max |u|."""
    low, high = gains["inertia_min"], gains["inertia_max"]

    def numbers(t: Table) -> tuple[float, float, float]:
        j = np.asarray(t["inertia_estimate"], dtype=float)
        u = np.asarray(t["voltage_command"], dtype=float)
        return float(np.nanmin(j)), float(np.nanmax(j)), float(np.nanmax(np.abs(u)))

    clip, eq19, none = numbers(table), numbers(printed), numbers(unprojected)
    within = low <= clip[0] and clip[1] <= high
    smallest = clip[2] < eq19[2] and clip[2] < none[2]

    def text(name: str, n: tuple[float, float, float]) -> str:
        return f"{name}: J_hat in [{n[0]:.3g}, {n[1]:.3g}], max |u| = {n[2]:.3g}"

    return Claim(
        "Fig 15",
        "u can be limited by the adaptive law: the projection keeps J_hat within [J_min, J_max], "
        "which bounds u.",
        within and smallest,
        "; ".join((text("projected", clip), text("eq 19 unclipped", eq19), text("none", none))),
        "J_hat within the bounds with the projection, and its max |u| below both eq 19 as "
        "printed (no clip) and eq 18 with no projection, in the same loop",
        false_on="eq 19 integrated without the clip, or bounds [0.1, 3]",
    )


def motor_position_tracks(table: Table) -> Claim:
    """Fig 17: the position reaches the ideal one quickly and then stays on it."""
    error = np.abs(position_error(table))
    t = np.asarray(table["t"])
    inside = error < MOTOR_REACH_BAND
    reached = float(t[np.argmax(inside)]) if np.any(inside) else math.inf
    late = _max_abs(error, _after(table, SETTLE_FROM))
    return Claim(
        "Fig 17",
        "On the real motor the position tracks the ideal one within a very short period.",
        reached < MOTOR_REACH_TIME and late < MOTOR_POSITION_TOLERANCE,
        f"|e| < {MOTOR_REACH_BAND:g} rad from t = {reached:.3f} s; max |e| after 2 s = "
        f"{late:.3g} rad",
        f"|e| < {MOTOR_REACH_BAND:g} rad before t = {MOTOR_REACH_TIME:g} s and max |e| after "
        f"{SETTLE_FROM:g} s < {MOTOR_POSITION_TOLERANCE:g} rad",
        false_on="the 1 kHz sign(s) drive on the double-damping motor",
    )


def motor_speed_smooth(table: Table) -> Claim:
    """Fig 17: "the speed has no oscillation"."""
    error = speed_error(table)
    rms = rms_after(error, table, SETTLE_FROM)
    ripple = ripple_after(error, table, SETTLE_FROM)
    return Claim(
        "Fig 17",
        "The speed on the real motor has no oscillation.",
        rms < SPEED_RMS_MAX and ripple < SPEED_RIPPLE_MAX,
        f"after 2 s: rms(omega - omega_d) = {rms:.3g} rad/s, ripple = {ripple:.3g} rad/s^2",
        f"after {SETTLE_FROM:g} s, rms(omega - omega_d) < {SPEED_RMS_MAX:g} rad/s and its "
        f"total variation per second < {SPEED_RIPPLE_MAX:g} rad/s^2",
        false_on="the 1 kHz sign(s) drive (arsmc_motor_1khz.yaml)",
    )


def chattering(table: Table, info: Mapping[str, Any] | None = None) -> float:
    """TV(u)/T of the applied voltage (V/s), as the metrics report it."""
    value = compute_metrics(table, info)["chattering"]
    return math.nan if value is None else float(value)


def less_oscillation(motor: Table, sign_motor: Table) -> Claim:
    """Fig 18 vs Fig 15: less oscillation of the control signal. Fig 15 is another model in
    other units, so the comparison that means something is the same motor at the same rate with
    eq 15's sign(s), the switching of Fig 15, in place of the boundary layer."""
    tv_motor, tv_sign = chattering(motor), chattering(sign_motor)
    return Claim(
        "Fig 18",
        "Compared with Fig 15's law (sign(s)), the motor's control signal has less oscillation.",
        tv_motor < tv_sign,
        f"TV(u)/T = {tv_motor:.3g} V/s with sat(s/phi) vs {tv_sign:.3g} V/s with sign(s), "
        "same motor, same 10 kHz",
        "total variation of u per second below that of the same drive with sign(s)",
        false_on="sign(s) in place of sat(s/phi)",
    )


def regime(table: Table, gains: Mapping[str, Any], t0: float = SETTLE_FROM) -> dict[str, float]:
    """What an ARSMC run did after ``t0``: time with |s| beyond the boundary layer (s; NaN for
    sign(s)), time with J_hat at a bound (s), max |u| (V), rms speed error (rad/s) and TV(u)/T."""
    t = np.asarray(table["t"], dtype=float)
    mask = t >= t0
    dt = float(np.median(np.diff(t)))
    s = np.abs(np.asarray(table["sliding_surface"], dtype=float))[mask]
    j = np.asarray(table["inertia_estimate"], dtype=float)[mask]
    low, high = gains["inertia_min"], gains["inertia_max"]
    at_bound = (j <= low * (1 + 1e-9)) | (j >= high * (1 - 1e-9))
    outside = math.nan
    if gains.get("boundary_layer", "sign") != "sign":
        outside = float(np.sum(s > gains["boundary_width"]) * dt)
    return {
        "time |s| > phi [s]": outside,
        "time J_hat at a bound [s]": float(np.sum(at_bound) * dt),
        "max abs(u) [V]": float(np.nanmax(np.abs(np.asarray(table["voltage"], dtype=float)))),
        "rms(omega - omega_d) [rad/s]": rms_after(speed_error(table), table, t0),
        "TV(u)/T [V/s]": chattering(table),
    }


def inside_boundary_layer(table: Table, gains: Mapping[str, Any]) -> Claim:
    """Ours, Figs 17/18: the smooth u is the linear regime of sat(s/phi), not sliding."""
    r = regime(table, gains)
    duration = float(np.asarray(table["t"])[-1]) - SETTLE_FROM
    outside = r["time |s| > phi [s]"]
    return Claim(
        "Figs 17/18 (ours)",
        "The smooth u of Figs 17/18 comes from the linear regime of sat(s/phi): after the "
        "transient |s| stays inside the layer, so u = J_hat w - (k_s + k/phi) s; J_hat sits on "
        "a bound much of the time.",
        outside == 0.0,
        f"after {SETTLE_FROM:g} s: |s| > phi for {outside:.3g} s of {duration:.3g} s; J_hat at a "
        f"bound {r['time J_hat at a bound [s]']:.3g} s "
        f"({r['time J_hat at a bound [s]'] / duration:.0%})",
        f"after {SETTLE_FROM:g} s, |s| <= phi at every sample (false for sign(s): no layer)",
        false_on="sign(s), or a layer of 1e-4 rad/s",
    )


def small_control(motor: Table, info: Mapping[str, Any]) -> Claim:
    """Fig 18: a small control signal, within the drive limit and never held at it."""
    m = compute_metrics(motor, info)
    v_max = m["voltage_max"] if m["voltage_max"] is not None else math.inf
    u = float(m["max_abs_voltage"])
    at_limit = float(m["time_at_limit"] or 0.0)
    duration = float(m["duration"])
    return Claim(
        "Fig 18",
        "With saturation the motor's control signal input is small.",
        u <= SMALL_U_FRACTION * v_max and at_limit <= LIMIT_TIME_FRACTION * duration,
        f"max |u| = {u:.3g} V (limit {v_max:g} V); at a limit {at_limit:.3g} s of {duration:g} s",
        f"max |u| <= {SMALL_U_FRACTION:g} V_max and time at a limit (law or drive) <= "
        f"{LIMIT_TIME_FRACTION:.0%} of the run",
        false_on="the 1 kHz sign(s) drive (arsmc_motor_1khz.yaml)",
    )


def bond_graph_equals_ode(bond_graph: Table, ode: Table) -> Claim:
    """Section 3: the two derivations give the same simulation."""
    scale = float(np.nanmax(np.abs(ode["omega"])))
    diff = float(np.nanmax(np.abs(np.asarray(bond_graph["omega"]) - np.asarray(ode["omega"]))))
    return Claim(
        "Section 3",
        "The bond graph and the ODE give the same simulation.",
        diff <= 1e-9 * scale,
        f"max |omega_BG - omega_ODE| = {diff:.2e} rad/s ({diff / scale:.1e} of the peak)",
        "max |omega_BG - omega_ODE| <= 1e-9 of the peak speed",
        false_on="a changed armature resistance on one side",
    )


def same_samples(ros: Table, in_process: Table, columns: Sequence[str]) -> Claim:
    """Ours: the ROS run and the in-process run of one experiment give the same samples."""
    n = len(ros["t"])
    diffs = {}
    for c in columns:
        a = np.asarray(ros[c], dtype=np.float64)
        b = np.asarray(in_process[c], dtype=np.float64)[:n]
        # The last row's applied voltage is unknown in the shorter run (no later sample).
        keep = np.isfinite(a)
        diffs[c] = float(np.max(np.abs(a[keep] - b[keep]))) if keep.any() else math.inf
    same = len(in_process["t"]) >= n and all(d == 0.0 for d in diffs.values())
    worst = max(diffs, key=diffs.get)
    return Claim(
        "Figs 17/18 (ours)",
        "The 10 kHz scenario run through ROS gives the in-process samples.",
        same,
        f"{n} samples; largest difference {diffs[worst]:.3g} ({worst})",
        f"every sample of {', '.join(columns)} identical (difference exactly 0)",
        false_on="another gain on one side",
    )


@dataclass(frozen=True)
class RateRun:
    """One teaching run: its control period (s), switching function, what it measured (s) and
    what the two sampled-data analyses predict at its period.

    ``steady_time_at_limit`` is the time at a limit (law or drive) after the transient,
    t >= SETTLE_FROM, over a window of ``steady_duration``; ``radius`` the spectral radius of the
    exact sampled loop of the law's linear part around the whole plant (inductance included,
    J_hat at its design value), ``radius_without_l`` |rho| of the first-order s-loop.
    """

    period: float
    boundary_layer: str
    time_at_limit: float
    duration: float
    steady_time_at_limit: float
    steady_duration: float
    radius: float
    radius_without_l: float

    @property
    def label(self) -> str:
        """``1.4 kHz sat``."""
        return f"{1e-3 / self.period:.3g} kHz {self.boundary_layer}"

    @property
    def steady_share(self) -> float:
        """Fraction of the steady window at a limit."""
        return self.steady_time_at_limit / self.steady_duration if self.steady_duration else 0.0


def _predicted_chatter(run: RateRun, radius: float, k: float, v_max: float) -> bool:
    """An unstable sampled linear loop, or sign(s) whose k alone reaches the limit."""
    return radius >= 1.0 or (run.boundary_layer == "sign" and k >= v_max)


def _observed_chatter(run: RateRun) -> bool:
    """At a limit after the transient."""
    return run.steady_time_at_limit > 0.0


def _rates_by_layer(chosen: Sequence[RateRun], runs: Sequence[RateRun]) -> str:
    """``sign: all 21 rates; sat: 1, 1.12 kHz``: the rates of ``chosen`` per switching function."""
    rates: dict[str, list[str]] = {}
    for r in chosen:
        rates.setdefault(r.boundary_layer, []).append(f"{1e-3 / r.period:.3g}")
    total = {layer: sum(r.boundary_layer == layer for r in runs) for layer in rates}
    return "; ".join(
        f"{layer}: all {total[layer]} rates"
        if len(values) == total[layer] > 1
        else f"{layer}: {', '.join(values)} kHz"
        for layer, values in rates.items()
    )


def bound_predicts_chattering(
    runs: Sequence[RateRun],
    bounds: Mapping[str, float],
    k: float,
    v_max: float,
    bounds_without_l: Mapping[str, float] | None = None,
) -> Claim:
    """Ours: which digital runs chatter at the limit is predicted by the exact sampled loop.

    Predicted to chatter: a run whose sampled linear loop, closed around the exact zero-order
    hold of the whole motor (inductance included), has a spectral radius >= 1 at its period
    (``run.radius``), or a sign(s) run whose switching gain alone reaches the drive limit
    (k >= V_max). Observed: the run is at a limit after the transient (t >= SETTLE_FROM). The
    prediction is a yes/no on stability, so the observation is too: past the bound the
    linear regime is lost to a limit cycle that only the voltage limit bounds, and the share of
    time it spends clipped grows with the radius (35 % of the time at 1.4 kHz sat, radius 1.07;
    70 % at 1 kHz, 2.4), while a stable run never comes near the limit after the transient
    (max |u| ~ 1.4 V). ``bounds`` (layer -> T_max with L) and ``bounds_without_l`` (the
    first-order bound, reported beside it with the runs it would mispredict) are for the text.
    """
    wrong = [r for r in runs if _predicted_chatter(r, r.radius, k, v_max) != _observed_chatter(r)]
    wrong_free = [
        r
        for r in runs
        if _predicted_chatter(r, r.radius_without_l, k, v_max) != _observed_chatter(r)
    ]

    def why(r: RateRun) -> str:
        at = f"at the limit {r.steady_share:.0%} of t >= {SETTLE_FROM:g} s"
        return f"{r.label} (radius {r.radius:.3g}, {at})"

    chattering = [r for r in runs if _observed_chatter(r)]
    text = ", ".join(f"{layer}: T < {t * 1e3:.3g} ms" for layer, t in bounds.items())
    if bounds_without_l:
        free = ", ".join(f"{layer} {t * 1e3:.3g} ms" for layer, t in bounds_without_l.items())
        text += f" (without L: {free})"
    low = [r for r in chattering if r.steady_share < CHATTER_LIMIT_FRACTION]
    shares = ", ".join(f"{r.label} {r.steady_share:.0%}" for r in low)
    if shares:
        shares = f" (at it less than {CHATTER_LIMIT_FRACTION:.0%} of that time: {shares})"
    return Claim(
        "Digital Figs 17/18 (ours)",
        "The exact sampled loop (with the inductance) and k vs V_max predict which digital "
        "drives chatter at the limit.",
        not wrong,
        f"bounds of the exact loop {text}; k = {k:g} V vs V_max = {v_max:g} V; at the limit "
        f"after {SETTLE_FROM:g} s: {_rates_by_layer(chattering, runs) or 'none'}"
        f"{shares}; {len(runs) - len(wrong)} of {len(runs)} predicted; mispredicted: "
        f"{', '.join(why(r) for r in wrong) or 'none'}; the bound without L would mispredict "
        f"{len(wrong_free)}: {_rates_by_layer(wrong_free, runs) or 'none'}",
        "for every run: (spectral radius of the exact ZOH loop with L >= 1, or sign(s) with "
        f"k >= V_max) <=> at a limit after {SETTLE_FROM:g} s",
    )


__all__ = [
    "Claim",
    "RateRun",
    "arsmc_tracks",
    "bond_graph_equals_ode",
    "bound_predicts_chattering",
    "inside_boundary_layer",
    "less_oscillation",
    "motor_position_tracks",
    "motor_speed_smooth",
    "overshoot_increases",
    "overshoot_matches_continuous",
    "position_error_increases",
    "projection_bounds",
    "regime",
    "same_samples",
    "sliding_decay",
    "small_control",
    "smc_worse_than_arsmc",
    "trajectories_converge",
]
