"""Section 1: the offline closed loop against solve_ivp and python-control.

"This project" is :func:`servo_sim.sim.loop.simulate` on the experiment (Plant with the exact
ZOH stepper, the law classes). The alternatives run the *same* loop (same law objects, same
saturation, same trace) with only the plant's integrator swapped: ``Plant.stepper`` is replaced
by one calling :func:`scipy.integrate.solve_ivp` once per control period with the command held.
python-control's ``input_output_response`` runs a discrete-time ``nlsys`` whose update function
steps the plant sampled by ``control.sample_system`` (ZOH) and calls the same law object.
The reference is solve_ivp Radau at rtol 1e-12 per control period.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from typing import Any
from unittest import mock

import control as ct
import numpy as np
from scipy.integrate import solve_ivp

from bench.common import EXPERIMENTS, Row, Section, fmt_time, interleaved, timed
from controllers.base import Measurement
from controllers.registry import make_law
from motor_sim.plant_settings import build_plant
from servo_sim.experiment import Experiment, load_experiment, load_experiments
from servo_sim.sim import loop as simulate_module
from servo_sim.sim.batch import variant
from servo_sim.sim.loop import simulate


class IvpStepper:
    """Drop-in for ExactStepper: ``solve_ivp`` over one period with the inputs held."""

    def __init__(self, eqs, period: float, method: str, rtol: float, atol: np.ndarray) -> None:
        self.eqs = eqs
        self.period = period
        self.method = method
        self.rtol = rtol
        self.atol = atol
        self.calls = 0

    def reset(self) -> None:
        """Nothing to forget (the plant calls this when its state is set)."""

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        A = self.eqs.A
        if self.eqs.nonlinear and any(r.coulomb_level for r in self.eqs.nonlinear):
            raise ValueError("the solve_ivp baseline covers models without Coulomb friction")
        b = self.eqs.B @ u

        def f(t: float, z: np.ndarray) -> np.ndarray:
            return A @ z + b

        kwargs: dict[str, Any] = {"jac": A} if self.method in ("Radau", "BDF", "LSODA") else {}
        sol = solve_ivp(
            f, (0.0, self.period), x, method=self.method, rtol=self.rtol, atol=self.atol, **kwargs
        )
        if not sol.success:
            raise RuntimeError(f"solve_ivp {self.method}: {sol.message}")
        self.calls += 1
        return sol.y[:, -1]

    def step_outputs(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, None]:
        """:meth:`step` as Plant.step calls it (the outputs are then computed from the state)."""
        return self.step(x, u), None


@contextmanager
def ivp_plants(method: str, rtol: float, atol: np.ndarray):
    """Within the block, simulate() builds plants stepped by solve_ivp."""

    def build(settings):
        plant = build_plant(settings)
        plant.stepper = IvpStepper(plant.eqs, plant.period, method, rtol, atol)
        return plant

    with mock.patch.object(simulate_module, "build_plant", build):
        yield


def control_response(exp: Experiment) -> dict[str, np.ndarray]:
    """The closed loop through python-control's ``input_output_response`` (discrete nlsys)."""

    plant = build_plant(exp.plant_settings)
    eqs = plant.eqs
    dsys = ct.sample_system(ct.ss(eqs.A, eqs.B, eqs.C, eqs.D), plant.period, method="zoh")
    Ad, Bd = np.asarray(dsys.A), np.asarray(dsys.B)
    spec = exp.controllers[0]
    law = make_law(spec.kind, spec.gains)
    tach_fed = getattr(law.gains, "feedback", "") == "tach_voltage"
    ref_gen = exp.reference.generator()
    rows = {q: eqs.output_index(q) for q in ("theta", "omega", "tach_voltage")}
    u = np.array([eqs.input_defaults.get(n, 0.0) for n in eqs.input_names])
    iv = eqs.input_index("voltage")
    vmax = plant.voltage_max

    def update(t, x, _inputs, _params):
        y = eqs.C @ x + eqs.D @ u
        tach = y[rows["tach_voltage"]] if tach_fed else math.nan
        cmd = law.update(t, Measurement(y[rows["theta"]], y[rows["omega"]], tach), ref_gen(t))
        if math.isfinite(cmd):
            u[iv] = min(max(cmd, -vmax), vmax)
        return Ad @ x + Bd @ u

    def output(t, x, _inputs, _params):
        return eqs.C @ x

    sys = ct.nlsys(
        update, output, states=eqs.n_states, inputs=0, outputs=len(eqs.output_names),
        dt=plant.period,
    )  # fmt: skip
    T = np.arange(exp.steps + 1) * plant.period
    resp = ct.input_output_response(sys, T, 0.0, X0=plant.x)
    y = np.asarray(resp.outputs)
    return {"theta": y[rows["theta"]], "omega": y[rows["omega"]]}


def _errors(trace: dict[str, np.ndarray], ref: dict[str, np.ndarray]) -> dict[str, float]:
    return {q: float(np.max(np.abs(trace[q] - ref[q]))) for q in ("theta", "omega")}


def _acc(err: dict[str, float]) -> str:
    return f"max\\|Δθ\\| {err['theta']:.1e} rad, max\\|Δω\\| {err['omega']:.1e} rad/s"


def scenarios(quick: bool) -> list[tuple[str, Experiment]]:
    arsmc = load_experiment(EXPERIMENTS / "arsmc_motor_1khz.yaml")
    pid = load_experiments(EXPERIMENTS / "pid_speed_ki_sweep.yaml")[0]
    if quick:
        arsmc = variant(arsmc, plant={"duration": 0.05})
        pid = variant(pid, plant={"duration": 0.05})
    return [
        (f"ARSMC real motor, {arsmc.duration:g} s at 1 kHz", arsmc),
        (f"PID speed step (k_i = 100), {pid.duration:g} s at 1 kHz", pid),
    ]


# (method, rtol, longest window in s simulated): Radau is ~10-40 ms per period at these
# tolerances, so it is timed on the first part of the long run only (same steps for both sides).
ALTERNATIVES = (
    ("RK45", 1e-6, 10.0),
    ("RK45", 1e-10, 10.0),
    ("Radau", 1e-6, 1.0),
    ("Radau", 1e-10, 0.3),
)
REFERENCE = ("DOP853", 1e-13)


def run(quick: bool) -> Section:
    sec = Section("offline", "1. Offline closed loop (in-process) vs solve_ivp / python-control")
    repeats = 1 if quick else 3
    simulate(variant(scenarios(True)[0][1], plant={"duration": 0.01}))  # warm caches, imports
    for label, exp in scenarios(quick):
        x_scale = np.maximum(np.abs(_states(exp)).max(axis=0), 1e-30)
        ref_t, ref_trace = _with_ivp(exp, REFERENCE[0], REFERENCE[1], REFERENCE[1] * x_scale)
        ref = {q: ref_trace.plant[q] for q in ("theta", "omega")}
        raw: dict[str, Any] = {"steps": exp.steps, "reference_time": ref_t, "alternatives": {}}
        project: dict[float, dict[str, Any]] = {}

        def ours(window: float, exp=exp, project=project) -> dict[str, Any]:
            if window not in project:
                e = variant(exp, plant={"duration": window}) if window < exp.duration else exp
                project[window] = interleaved({"p": lambda e=e: simulate(e)}, repeats)["p"]
            return project[window]

        base = ours(exp.duration)
        err_ours = _errors({q: base["result"].plant[q] for q in ("theta", "omega")}, ref)
        raw["project"] = {"times": base["times"], "median": base["median"], "error": err_ours}
        sec.rows.append(
            Row(f"{label}: this project (exact ZOH)", fmt_time(base["median"]), "—", "—",
                _acc(err_ours))
        )  # fmt: skip
        for method, rtol, longest in ALTERNATIVES[:3] if quick else ALTERNATIVES:
            window = min(exp.duration, longest if not quick else exp.duration)
            e = variant(exp, plant={"duration": window}) if window < exp.duration else exp
            t_alt, alt = _with_ivp(e, method, rtol, rtol * x_scale)
            n = e.steps + 1
            err = _errors({q: alt.plant[q] for q in ("theta", "omega")},
                          {q: ref[q][:n] for q in ref})  # fmt: skip
            mine = ours(window)
            name = f"solve_ivp {method} rtol {rtol:g}"
            raw["alternatives"][name] = {
                "window_s": window, "time": t_alt, "project_time": mine["median"], "error": err,
            }  # fmt: skip
            where = "" if window == exp.duration else f" (first {window:g} s)"
            sec.rows.append(
                Row(f"{label} vs {name}{where}", fmt_time(mine["median"]), fmt_time(t_alt),
                    f"{t_alt / mine['median']:.1f}x faster", f"alt: {_acc(err)}")
            )  # fmt: skip
        t_ct, ct_out = timed(lambda e=exp: control_response(e))
        err = _errors(ct_out, ref)
        raw["alternatives"]["python-control input_output_response"] = {"time": t_ct, "error": err}
        sec.rows.append(
            Row(f"{label} vs python-control input_output_response (discrete nlsys, ZOH)",
                fmt_time(base["median"]), fmt_time(t_ct), f"{t_ct / base['median']:.1f}x faster",
                f"alt: {_acc(err)}")
        )  # fmt: skip
        sec.raw[label] = raw
    # The brief's reference (Radau rtol 1e-12 per period) takes ~140 ms per period here (750
    # internal steps): checked against DOP853 rtol 1e-13 on a short run instead of used for 10 s.
    short = variant(scenarios(True)[0][1], plant={"duration": 0.01 if quick else 0.05})
    x_scale = np.maximum(np.abs(_states(short)).max(axis=0), 1e-30)
    t_r, radau = _with_ivp(short, "Radau", 1e-12, 1e-12 * x_scale)
    t_d, dop = _with_ivp(short, REFERENCE[0], REFERENCE[1], REFERENCE[1] * x_scale)
    diff = _errors({q: radau.plant[q] for q in ("theta", "omega")},
                   {q: dop.plant[q] for q in ("theta", "omega")})  # fmt: skip
    sec.raw["reference_check"] = {
        "duration": short.duration, "radau_1e-12_time": t_r, "dop853_1e-13_time": t_d,
        "difference": diff,
    }  # fmt: skip
    sec.notes.append(
        f"Reference: the same loop with solve_ivp {REFERENCE[0]} rtol {REFERENCE[1]:g} (atol = "
        "rtol times each state's largest magnitude) per control period. The brief's Radau rtol "
        f"1e-12 costs {t_r / short.steps * 1e3:.0f} ms per period here (~750 internal steps of "
        f"1.3 µs), too slow for 10 s; on the first {short.duration:g} s of the ARSMC run it "
        f"agrees with the {REFERENCE[0]} reference to {_acc(diff)}. Every variant runs the same "
        "loop (law objects, saturation, trace); only Plant.stepper differs. Radau is timed on "
        "the first part of the 10 s run, against this project on the same steps. This project: "
        "median of the repeats; each alternative ran once."
    )
    return sec


def _states(exp: Experiment) -> np.ndarray:
    """The state trajectory of a run of ``exp`` (for the atol scales)."""
    states = []

    class Spy:
        def __init__(self, inner) -> None:
            self.inner = inner

        def reset(self) -> None:
            self.inner.reset()

        def step_outputs(self, x, u):
            states.append(np.array(x))
            return self.inner.step_outputs(x, u)

    def build(settings):
        plant = build_plant(settings)
        plant.stepper = Spy(plant.stepper)
        return plant

    short = variant(exp, plant={"duration": min(exp.duration, 2.0)})
    with mock.patch.object(simulate_module, "build_plant", build):
        simulate(short)
    return np.array(states)


def _with_ivp(exp: Experiment, method: str, rtol: float, atol: np.ndarray):
    with ivp_plants(method, rtol, atol):
        return timed(lambda: simulate(exp))
