"""Which engine steps a set of a study: the vectorised batch where it applies, else the scalar loop.

The rule is a function of the set's experiment alone, so it cannot depend on chunking, workers
or executor (``docs/studies.md``, "Which sets the batch runs"):

* the study's structure (the same for every set): a closed loop with exactly one controller
  whose law the batch has (:data:`servo_sim.sim.batch.SUPPORTED_LAWS`), and no scheduled event
  but load-torque steps and ramps (which are part of the load profile; the batch steps no other
  event, so a gain change, a reference change or a plant parameter change would be lost);
* the set's plant: no Coulomb friction above zero and no other static nonlinear element, as
  :func:`servo_sim.sim.batch.plan_batch` decides it.

Every other set runs through :func:`servo_sim.sim.loop.simulate`, the loop of
``servo-sim run --in-process`` (:mod:`servo_sim.study.scalar_sets`).
"""

from __future__ import annotations

from servo_sim.experiment import Experiment
from servo_sim.sim.batch import SUPPORTED_LAWS, BatchError, BatchPlan, plan_batch

BATCH = "batch"
SCALAR = "scalar"
#: Events the batch steps (compiled into the load profile by the experiment loader).
BATCH_EVENTS = ("load_torque",)
#: Plant steps per chunk of sets the scalar loop runs (~0.7 s of one core here for the Fig 14
#: model at 10 substeps, against ~50 ms a chunk costs besides its sets; a study of a few long
#: sets still spreads over the workers, one set a chunk).
SCALAR_STEPS_PER_CHUNK = 20_000


def structure_refusal(exp: Experiment) -> str | None:
    """Why no set of ``exp``'s study can run in the batch (None: its plant decides per set)."""
    if not exp.closed_loop or exp.reference is None:
        return "open loop (the batch runs closed loops)"
    if len(exp.controllers) != 1:
        return f"{len(exp.controllers)} controllers (the batch runs one)"
    kind = exp.controllers[0].kind
    if kind not in SUPPORTED_LAWS:
        return f"controller type {kind!r} (the batch runs {', '.join(SUPPORTED_LAWS)})"
    for e in exp.events:
        if e.kind not in BATCH_EVENTS:
            return f"a {e.kind} event at t = {e.t:g} s (the batch steps load-torque events only)"
    return None


def set_plan(exp: Experiment) -> tuple[BatchPlan | None, str | None]:
    """The set's batch plan, or None and why the batch cannot run it (the scalar loop will)."""
    refusal = structure_refusal(exp)
    if refusal is not None:
        return None, refusal
    try:
        return plan_batch([exp]), None
    except BatchError as err:
        return None, str(err)


def engine_of(exp: Experiment) -> str:
    """:data:`BATCH` or :data:`SCALAR` for one set's experiment (plant set up at its values)."""
    return BATCH if set_plan(exp)[0] is not None else SCALAR


def scalar_chunk_size(steps: int) -> int:
    """Sets per chunk for sets the scalar loop runs: about :data:`SCALAR_STEPS_PER_CHUNK`
    steps a chunk, at least one set and at most 1000."""
    return max(1, min(1000, SCALAR_STEPS_PER_CHUNK // (steps + 1)))


__all__ = [
    "BATCH",
    "SCALAR",
    "engine_of",
    "scalar_chunk_size",
    "set_plan",
    "structure_refusal",
]
