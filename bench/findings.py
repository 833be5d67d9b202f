"""The "Findings" list: headline ratios against the issue's targets, from the raw numbers."""

from __future__ import annotations

from typing import Any

from bench.common import Section


def _get(sections: list[Section], key: str) -> dict[str, Any]:
    for s in sections:
        if s.key == key:
            return s.raw
    return {}


def findings(sections: list[Section]) -> list[str]:
    out: list[str] = []
    off = _get(sections, "offline")
    for label, raw in off.items():
        if not isinstance(raw, dict) or "alternatives" not in raw:
            continue
        alts = raw["alternatives"]
        mine = raw["project"]["error"]
        parts = []
        for name, a in alts.items():
            if not name.startswith("solve_ivp"):
                continue
            mt = a["project_time"]
            eq = a["error"]["theta"] <= max(mine["theta"], 1e-14) * 10
            parts.append(f"{name} {a['time'] / mt:.0f}x" + (" (≈ equal accuracy)" if eq else ""))
        ct = alts.get("python-control input_output_response")
        pc = f"; python-control {ct['time'] / raw['project']['median']:.1f}x" if ct else ""
        out.append(f"Offline, {label}: this project is faster than " + ", ".join(parts) + pc
                   + ". Target >= 50x vs solve_ivp at equal or better accuracy: "
                   + _verdict(alts, raw) + ".")  # fmt: skip
    bat = _get(sections, "batch")
    for label, raw in bat.items():
        if isinstance(raw, dict) and "batch_time" in raw:
            r = raw["loop_time_for_N"] / raw["batch_time"]
            d = raw["max_abs_difference"]
            out.append(
                f"Batch, {label}, N = {raw['N']}: {r:.0f}x faster than the loop "
                f"(target >= 20x: {'met' if r >= 20 else 'missed'}); max difference "
                f"{d['plant_outputs']:.1e} (outputs), {d['law_signals']:.1e} (law signals)."
            )
    lock = _get(sections, "lockstep")
    if "events" in lock:
        for kind in ("events", "single"):
            f, b = lock[kind]["full_graph"], lock[kind]["pingpong"]
            share = lock[kind].get("share", f["steps_per_s"] / b["rate"])
            out.append(
                f"Lockstep ({kind} executor): {f['steps_per_s']:.0f} steps/s = {share:.0%} of the "
                f"bare ping-pong's {b['rate']:.0f} round trips/s (median of the pairs' ratios; "
                "target >= 60%: "
                f"{'met' if share >= 0.6 else 'missed'}), real-time factor "
                f"{f['real_time_factor']:.2f} (target >= 2: "
                f"{'met' if f['real_time_factor'] >= 2 else 'missed'})."
            )
    rt = _get(sections, "realtime")
    if "rate_hz" in rt.get("1000Hz", {}):
        r = rt["1000Hz"]
        out.append(
            f"Realtime 1 kHz: {r['rate_hz']:.0f} Hz achieved, p99 jitter "
            f"{r['jitter_p99_s'] * 1e6:.0f} µs = {r['jitter_p99_s'] / 1e-3:.0%} of the period "
            f"(target <= 20%: {'met' if r['jitter_p99_s'] <= 2e-4 else 'missed'})."
        )
    rec = _get(sections, "recorder")
    if "n" in rec:
        rate = rec["n"] / rec["until_acked_seconds"]
        out.append(
            f"Recorder: {rate:.0f} msg/s with {rec['lost']} lost, "
            f"{rate / (rec['n'] / rec['bare_seconds']):.2f} of the bare rosbags writer."
        )
    sc = _get(sections, "scaling")
    if "length" in sc:
        out.append(
            "Scaling: linear in steps, R² "
            f"{sc['length']['fit']['r2']:.4f} (length), {sc['rate']['fit']['r2']:.4f} (rate), "
            f"{sc['ros']['fit']['r2']:.4f} (ROS lockstep, a = {sc['ros']['fit']['a_s']:.1f} s "
            "start-up)."
        )
    for sec in sections:
        out += sec.findings
    return out + ANALYSIS


def _verdict(alts: dict[str, Any], raw: dict[str, Any]) -> str:
    mine = raw["project"]["error"]["theta"]
    best = None
    for name, a in alts.items():
        if name.startswith("solve_ivp") and a["error"]["theta"] <= max(mine, 1e-14) * 10:
            r = a["time"] / a["project_time"]
            best = r if best is None else min(best, r)
    if best is None:
        return "no solve_ivp setting reached our accuracy"
    verdict = "met" if best >= 50 else "missed"
    return f"{verdict} (slowest setting at equal accuracy: {best:.0f}x)"


#: Analysis written from pyinstrument profiles and micro-timings on this machine (see README.md);
#: the numbers are from the session that produced this suite, not re-measured by each run.
ANALYSIS: list[str] = [
    "**What limits the offline loop (profile of the 10 s ARSMC run, 10^4 steps, ~0.6 s):** "
    "ExactStepper.step is ~45% of the loop: the bond-graph motor carries a Coulomb element of "
    "level 0 (F_c = 0), so eqs.nonlinear is non-empty and every period runs 10 substeps through "
    "_substep/_extended_input/_advance (concatenate, frozenset, dict look-ups): 40.8 µs per "
    "step, against 1.5 µs for `phi @ x + gamma @ u` over the whole period. Plant.sample costs "
    "8.0 µs (StateEquations.outputs evaluates the zero-level friction law every step; "
    "C @ x + D @ u alone is 1.5 µs). The law (Arsmc.update ~7 µs) and the reference (~4 µs) "
    "are small.",
    "**Proposed fix 1 (ExactStepper, measured):** decide the fast path on *active* nonlinear "
    "elements: when `not self._coulomb and not self._other` (level-0 Coulomb elements are "
    "already dropped from _coulomb), use substeps = 1 and `phi @ x + gamma[:, :m] @ u` with "
    "Phi/Gamma over the full period. Measured with a stand-in stepper in the unchanged loop: "
    "simulate(arsmc_motor 10 s) 0.584 s -> 0.198 s (2.9x), outputs equal to 1.8e-14 (it is the "
    "same exact map). Applied to the ratios above (only this project's time changes), the "
    "equal-accuracy solve_ivp RK45 rtol 1e-10 ratio would go from ~58x to ~170x (ARSMC) and "
    "from ~16x to ~45x (PID 0.3 s, where the ~13 ms plant build and sympy set-up of a short "
    "run remain; with fix 3 it would pass 50x).",
    "**Proposed fix 2 (Plant/StateEquations):** skip `nonlinear_efforts` in outputs() when the "
    "output gain is zero or all elements are inactive (8.0 -> ~1.5 µs per sample), and build "
    "PlantSample from one `y.tolist()` instead of a dict of float() calls. **Fix 3:** cache "
    "`models.equations` (the sympy derivation, ~0.38 s on a cold cache, 13 ms warm) per "
    "(model file, values), it dominates short runs and every ROS parameter rebuild.",
    "**OpenBLAS threads:** with the default thread pool on this loaded 2-core machine, one "
    "scipy expm of a 4x4 matrix took 2.4 ms instead of 12 µs and build_plant 21 ms instead of "
    "0.85 ms (measured with/without OPENBLAS_NUM_THREADS=1); Radau's tiny LU solves suffer the "
    "same. The suite therefore pins OPENBLAS_NUM_THREADS=1 for its own process; setting it "
    "(or threadpoolctl's limit of 1) in the node processes and the CLI is a free speed-up for "
    "every plant build and parameter change.",
    "**python-control is faster than this project on the PID step** because its discrete "
    "nlsys loop does one `Ad @ x + Bd @ u` per step while our stepper does the 10 substeps "
    "above; fix 1 removes that gap (1.5 µs vs 40.8 µs per step).",
    "**Batch (servo_sim.batch):** ~2 ms per step for N = 1000 (one einsum over (N, 3, 7) plus "
    "~40 vector operations of the laws and output writes): per set ~2 µs per step against "
    "~60 µs in the single loop. The ratio falls for short runs (0.3 s PID) where the per-set "
    "set-up (sympy equations, ~1 ms per set) dominates the batch; caching the equations (fix 3) "
    "helps both.",
    "**Lockstep through ROS:** each step is ~15 DDS messages (5 plant topics, reference, "
    "command, 7 controller signals, all also to the recorder) handled by 4 Python processes "
    "on 2 cores, against one message each way in the ping-pong; the rate is bounded by Python "
    "callback cost per message (~50-100 µs each incl. rclpy (de)serialization) and by context "
    "switches. What would fix it: publish the controller signals only on request (or as one "
    "array message instead of 7 Vector3Stamped), let the plant publish one combined state "
    "message per step, and take the recorder off the critical path (it is reliable keep-all, "
    "so back-pressure from it stalls the loop). Measured here: the full graph is far below "
    "60% of the bare round trip, and real time is not reached on this loaded machine.",
    "**Recorder:** with back-pressure the Python recorder sustains ~2.5k msg/s here (the bare "
    "rosbags writer ~260k msg/s in-process): the limit is one rclpy callback per message on "
    "the SingleThreadedExecutor (the recorder keeps it because the EventsExecutor stalled with "
    "raw keep-all subscriptions), i.e. Python wait-set and take overhead of ~0.4 ms per "
    "message on this loaded machine, not the MCAP writing (~4 µs per message). Fixes: take "
    "several samples per wake-up (a waitable that drains the reader), the EventsExecutor once "
    "its raw keep-all issue is fixed, or the C++ rosbag2 recorder. In the quick run (2000 "
    "messages) the DDS history absorbs the burst, so its acked rate is much higher.",
    "**Realtime:** the plant's rclpy timer at 1-2 kHz runs in a Python process competing with "
    "3 other nodes and the probe for 2 cores; the achieved rate falls short and the jitter "
    "p99 is far above 20% of the period. A fix needs a dedicated core (taskset/SCHED_FIFO) or "
    "a C++ plant timer; at these loads Python timers cannot hold 0.2 ms p99.",
]
