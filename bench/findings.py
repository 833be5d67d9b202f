"""The "Findings" list: headline ratios against the issue's targets, from the raw numbers."""

from __future__ import annotations

import math
import statistics
from typing import Any

from bench.common import Section


def _get(sections: list[Section], key: str) -> dict[str, Any]:
    for s in sections:
        if s.key == key:
            return s.raw
    return {}


def _targets_1khz(name: str, r: dict[str, Any]) -> str:
    """Issue 14's two targets for the 1 kHz Figs 17/18 drive, judged on ``r``."""
    if name != "arsmc_motor_1khz":
        return ""
    rtf = r["sim_s"] / r["ros_s"]
    return (
        f" Targets: in-process <= 1 s {'met' if r['in_process_s'] <= 1.0 else 'missed'}, "
        f"through ROS >= 1.5x real time {'met' if rtf >= 1.5 else 'missed'} (median of "
        f"{len(r.get('ros_all_s', [r['ros_s']]))} ROS runs)."
    )


def _end_to_end(sections: list[Section]) -> list[str]:
    """Headline lines: the full commands against the naive loop, and the nonlinear step."""
    out = []
    e2e = _get(sections, "end_to_end")
    for name, r in e2e.items():
        if isinstance(r, dict) and "sim_s" in r:
            out.append(
                f"End to end, `servo-sim run {name}.yaml`: in-process {r['in_process_s']:.2f} s "
                f"(CPU {r.get('in_process_cpu_s', math.nan):.2f} s) "
                f"= {r.get('ratio', r['naive_s'] / r['in_process_s']):.1f}x faster than the "
                "naive solve_ivp loop (median of the interleaved pairs) "
                f"({r['naive_s']:.2f} s, no recording, start-up not counted; by CPU time "
                f"{r.get('naive_cpu_s', math.nan) / r.get('in_process_cpu_s', math.nan):.1f}x, "
                f"load {r.get('load_1min', math.nan):.1f}); through ROS "
                f"{r['ros_s']:.1f} s (real-time factor {r['sim_s'] / r['ros_s']:.2f})."
                + _targets_1khz(name, r)
            )
    if "reproduce" in e2e:
        r = e2e["reproduce"]
        out.append(f"`servo-sim reproduce --in-process`: {r['in_process_s']:.1f} s, CPU "
                   f"{r.get('in_process_cpu_s', math.nan):.1f} s over the workers, load "
                   f"{r.get('load_1min', math.nan):.1f} (target < 10 s: "
                   f"{'met' if r['in_process_s'] < 10 else 'missed'}); through ROS "
                   f"{r['ros_s']:.0f} s.")  # fmt: skip
    if "imports" in e2e:
        i = e2e["imports"]
        out.append(f"Start-up imports: --help {i['--help']:.2f} s, a 1 s in-process run "
                   f"{i['1 s run']:.2f} s against {i['numpy']:.2f} s for `import numpy` alone in "
                   "the same run (target < 0.5 s).")  # fmt: skip
    nl = _get(sections, "nonlinear")
    if "ratio" in nl:
        per = nl["per_step_s"]
        out.append(f"Coulomb stick-slip Plant.step {per['coulomb'] * 1e6:.1f} µs = "
                   f"{nl['ratio']:.2f}x the linear model's {per['linear'] * 1e6:.1f} µs "
                   f"(target <= 2x: {'met' if nl['ratio'] <= 2 else 'missed'}); the closed loop "
                   f"{nl['loop_ratio']:.2f}x; max|Δθ| {nl['max_abs_dtheta']:.1e} rad against "
                   "stepping every substep.")  # fmt: skip
    return out


def _lockstep_breakdown(lock: dict[str, Any]) -> list[str]:
    """Where a lockstep step goes, per node process and per message, from section 3's runs."""
    cpu = lock["events"].get("cpu_us_per_step") or {}
    prof = (lock.get("profile") or {}).get("profile") or {}
    if not cpu:
        return []
    parts = [f"{name} {us:.0f} µs" for name, us in sorted(cpu.items())]
    text = (
        f"**Where a lockstep step goes** (EventsExecutor, load average "
        f"{lock['events'].get('load_average', [float('nan')])[0]:.1f}): CPU per step "
        f"{sum(cpu.values()):.0f} µs on 2 cores ({', '.join(parts)}), against "
        f"{1e6 / lock['events']['full_graph']['steps_per_s']:.0f} µs of wall time per step."
    )
    if prof:
        each = [
            f"{node} {p['publishes_per_step']:.1f} publishes x {p['us_per_publish']:.0f} µs + "
            f"Python {p['python_us_per_step']:.0f} µs"
            for node, p in sorted(prof.items())
        ]
        text += (
            " Profiled (cProfile, Python an upper bound): " + "; ".join(each) + ". The rest of "
            "each process's CPU is rclpy's C take and wait and Fast DDS's own threads; the "
            "recorder takes the command and the reference of every step and the batches raw."
        )
    return [text]


def findings(sections: list[Section]) -> list[str]:
    out: list[str] = _end_to_end(sections)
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
        out.extend(_lockstep_breakdown(lock))
    rt = _get(sections, "realtime")
    for key, how in (("1000Hz", "normal scheduler"), ("1000Hz_fifo80", "SCHED_FIFO 80")):
        if "rate_hz" in rt.get(key, {}):
            r = rt[key]
            out.append(
                f"Realtime 1 kHz ({how}): {r['rate_hz']:.0f} Hz achieved, p99 jitter "
                f"{r['jitter_p99_s'] * 1e6:.0f} µs = {r['jitter_p99_s'] / 1e-3:.0%} of the "
                f"period (target <= 20%: {'met' if r['jitter_p99_s'] <= 2e-4 else 'missed'}), "
                f"state→command latency p99 {r['latency_p99_s'] * 1e6:.0f} µs."
            )
    for key, how in (("plant_alone", "normal scheduler"), ("plant_alone_fifo80", "SCHED_FIFO 80")):
        if key in rt:
            j = rt[key]["median_run"]["wake_jitter_us"]
            out.append(
                f"Realtime 1 kHz, the plant's own wake-up jitter without the probe ({how}): "
                f"p99 {j['p99']:.0f} µs = {j['p99'] / 1e3:.0%} of the period (target <= 20%: "
                f"{'met' if j['p99'] <= 200 else 'missed'}; median of the runs by p99)."
            )
    rec = _get(sections, "recorder")
    if "n" in rec:
        rate = rec["n"] / rec["until_acked_seconds"]
        out.append(
            f"Recorder: {rate:.0f} msg/s with {rec['lost']} lost, "
            f"{rate / (rec['n'] / rec['bare_seconds']):.2f} of the bare rosbags writer."
        )
    if "in_process_bag" in rec:
        b = rec["in_process_bag"]
        bulk = b["messages"] / statistics.median(b["bulk_s"])
        ref = b["messages"] / statistics.median(b["rosbags_s"])
        out.append(
            f"In-process bag writing: {bulk:.0f} msg/s against {ref:.0f} msg/s for rosbags' "
            f"writer message by message on the same trace ({bulk / ref:.1f}x; target >= 200k "
            f"msg/s: {'met' if bulk >= 2e5 else 'missed'}); byte-equal: {b['byte_equal']}."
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


#: Analysis written from pyinstrument profiles, per-process CPU times and micro-timings on this
#: machine; the numbers are from the session that produced them, not re-measured by each run.
ANALYSIS: list[str] = [
    "**Offline loop (profile of the 0.3 s PID step, ~5 ms):** the law's update is about a third "
    "(Pid._step and the finiteness/snapshot bookkeeping of ControlLaw.update), Plant.sample a "
    "fifth, the loop's own bookkeeping a fifth, the exact step (`phi @ x + gamma @ u`, one "
    "product per period since level-0 Coulomb elements no longer force substeps) under a "
    "tenth; plant build and set-up ~0.25 ms. Fixed in this suite's history: the linear fast "
    "path of ExactStepper (2.9x on the ARSMC run), read-only cached equations, an O(1) check "
    "for due events (Schedule.due scanned its list every step) and index-based samples "
    "(5.4 -> 4.9 ms on the PID run).",
    "**OpenBLAS threads:** with the default thread pool on this loaded 2-core machine one scipy "
    "expm of a 4x4 matrix took 2.4 ms instead of 12 µs (build_plant 21 ms instead of "
    "0.85 ms); the suite pins OPENBLAS_NUM_THREADS=1 for its own process.",
    "**python-control** runs the same discrete loop through its nlsys machinery, 1.1-2.4x "
    "slower than the project's loop at the same (exact) accuracy.",
    "**Batch (servo_sim.sim.batch):** ~0.2 ms per step for N = 1000 (3 einsums over the stacked "
    "maps, sets on the last axis, plus ~40 vector operations of the law), i.e. ~0.2 µs per "
    "set and step against ~16 µs in the single loop. What kept the ratio under 20x: set-up "
    "(comparing the sets' references by dumping each to YAML, 0.3 s for 1000 sets; a sympy "
    "`subs` of the friction level per new parameter set, 0.6 ms each, now compiled once like "
    "the matrices; identical plant sets of a gain sweep derived once each) and memory: the "
    "10 s run writes 1.2 GB of outputs, and the first touch of each 8 KiB row cost ~19 µs in "
    "two 4 KiB page faults against 1.4 µs for the write (outputs now live in one block advised "
    "for huge pages: 10 s batch 6.1 -> 2.5 s), plus a final copy into set-major order (now "
    "transposed views).",
    "**Lockstep through ROS (profiles and per-process CPU, 10^4 ARSMC steps):** one DDS "
    "publish costs ~0.1 ms here, mostly the wake-up of the receiving process on 2 shared "
    "cores. Per step the graph used 1.2 ms of CPU: plant 0.40 ms (5 publishes), controller "
    "0.37 ms, reference 0.23 ms, recorder 0.21 ms, against 2 messages per round trip in the "
    "ping-pong. Done in the project: the controller's 7 signal topics became one "
    "`/<node>/signals` message (per-signal topics on request), the reference generator "
    "answers ahead (off the critical path), the plant publishes what the controllers wait "
    "for first, the recorder drains bursts instead of one executor round per message (its CPU "
    "per step 0.55 -> 0.16 ms), 17% -> 33-38% of the bare round trip and 0.35x -> 1.1x real "
    "time. Issue 14 (measured 2026-12-15 at load averages 11-25, interleaved with the previous "
    "code): the nodes build no rclpy message per step any more (motor_sim.ros.wire packs and "
    "reads the CDR bytes; rclpy's own conversion and deserialization cost 14-70 µs per "
    "message), and the reference generator answers up to 50 steps ahead and takes its /clock "
    "ticks in bursts. Against the previous code in interleaved pairs of 3 s runs beside the "
    "ping-pong: the 3 pairs at load 12-13 gave 1124/696/988 against 442/585/498 steps/s "
    "(54/27/45 % of the ping-pong against 21-23 %) and 988/1309/1221 against 1916/1549/1705 µs "
    "of CPU per step; 7 earlier pairs at load 15-24, median 1.5x the steps/s (0.6-1.9x) and "
    "-16 % CPU (-48 to +27 %). Measured and not adopted: "
    "Fast DDS asynchronous publishing (RMW_FASTRTPS_PUBLICATION_MODE=ASYNCHRONOUS: 20-60 % more "
    "CPU per step), UDP instead of shared memory (FASTDDS_BUILTIN_TRANSPORTS=UDPv4: the same "
    "CPU), pinning every thread of each process (plant and controller on one core beat them "
    "on separate cores in both rounds, 1.1-2x, but the machine is shared with other work, so "
    "nothing is pinned; since revisited, below). What limits the rest: the Python code of a "
    "step is a small part of each process's CPU (section 3's profiled rows, and py-spy with "
    "native frames: in the plant's and the controller's main thread 35-45 % of the on-CPU "
    "samples are Fast DDS's synchronous shared-memory write of a publish, 13-17 % of them "
    "sem_post, the wake-up of each reader process). A delivery costs the sender that wake-up "
    "and the reader's process a wake-up on the same two cores, so the lever is deliveries, "
    "not bytes. Done for it (2026-12-15): the plant publishes one /motor/state per step "
    "instead of 5 contract topics (those go on the wire only to subscribers; the recorder "
    "writes them from the state, byte for byte), the recorder takes /motor/state and the "
    "signals in batches of 20 steps (motor_sim.ros.batches) instead of every step, and the "
    "plant and the controller share one core (motor_sim.ros.affinity: the handoff is a "
    "context switch, not a wake-up of the other vCPU). Deliveries per step 12 -> 6.1. "
    "Measured side by side with the code before (interleaved 3 s runs through "
    "bench.ros_common.ros_run, load 1.4-2.2): 3081/2928/2052 steps/s against 2044/1932/1696 "
    "(1.2-1.5x), CPU per step 523-762 against 704-882 µs. The separate levers on the 10 s "
    "`servo-sim run` (wall of the run, 3 interleaved rounds each): one state message 5.8/5.6/5.3 "
    "-> 4.8/4.6/5.2 s; then the recorder without per-step state and signals 5.1-5.9 -> "
    "4.6-5.7 s; the core binding 5.0-5.9 -> 4.5-5.1 s; both 5.5-5.9 -> 4.0-4.2 s. Measured and "
    "not adopted: polling for the command (spin_once(0) for up to 300 µs before blocking): "
    "5.5-5.7 against 5.0-5.5 s, it takes the core the controller needs. End to end, the 10 s "
    "`servo-sim run config/experiments/arsmc_motor_1khz.yaml` through ROS (start-up, bag and "
    "summary included), interleaved: at load 13-14 previous code 39.4 and 50.9 s, this code "
    "39.2 and 32.7 s (RTF 0.25 and 0.31; the run itself 28.6/39.3 s against 26.0/20.1 s); at "
    "load 18-21 59.4/59.9 s against 56.1/48.0 s (target RTF 1.5: missed at those loads; "
    "section 0's arsmc_motor_1khz row now measures it in every run of the bench). The rest is "
    "start-up and the "
    "summary reading the bag back: 4.2 s of CPU for the 80k messages of that run, 60 % of it in "
    "rosbags' per-message deserialize_cdr, the next lever for runs through ROS.",
    "**Start-up and shutdown of a run** (the scaling intercept a, 8 s before): a finished "
    "node waited up to Fast DDS's 3 s heartbeat period for its last acknowledgements "
    "(config/fastdds.xml sets 50 ms), and the controllers imported matplotlib, sympy and "
    "scipy.optimize they never use (now lazy). A 10-step ARSMC run through ROS: 7-10 s -> "
    "2.8 s.",
    "**Recorder:** one rclpy executor round per message capped it at ~2.5k msg/s; taking every "
    "queued message after each wake-up (motor_sim.ros.rclpy_compat.queued) and pausing 2 ms "
    "between bursts gives ~30k msg/s acked with none lost. The bare rosbags writer is "
    "in-process and has no DDS to drain, so it stays faster.",
    "**Realtime:** the plant steps at absolute deadlines (a periodic rclpy timer drifted and "
    "skipped ticks: 694-868 Hz achieved at 1 kHz), the drivers answer only the newest state "
    "(state->command latency p99 from ~60-150 ms to a few ms) and the watchdog starts with "
    "the first step. The remaining jitter is the scheduling of five Python processes on two "
    "cores: with the normal scheduler p99 is 2-3 periods; SCHED_FIFO (`realtime_priority`, "
    "as pendulum_control uses) for the plant's stepping thread and the probe brings p50 to "
    "~0.1 ms and p99 to about one period. The outliers left were deadline misses (a late step "
    "runs at once, so one interval is long and the next short) while the Fast DDS threads ran "
    "on the normal scheduler: the stepping thread waits on their locks (priority inversion), "
    "and one of them preempted there by an ordinary process makes the step late. With the "
    "plant's other threads at SCHED_FIFO one below the stepping thread (2026-12-15), the "
    "plant's own wake-up jitter p99 at 1 kHz without the probe fell from 152/333/263 µs to "
    "58/57/69 µs in three interleaved pairs of 3 s runs (late steps 2/4/0 against 0/1/2). The "
    "probe's own numbers stay higher: it is one more Python process on the two cores, and "
    "what it sees includes its own wake-ups and the DDS delivery.",
]
