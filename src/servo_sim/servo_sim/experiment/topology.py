"""What a run consists of: its nodes, their parameters and the topics recorded.

Shared by the ROS orchestration and the in-process loop, so both write the same bag.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from controllers.registry import default_signals
from motor_sim import nodes, topics
from motor_sim.events import to_parameter
from motor_sim.topics import REFERENCE
from servo_sim.experiment import ControllerSpec, Experiment, yaml_text

RECORDER_NODE = nodes.RECORDER
#: Seconds the recorder waits for missing messages after the last report (a node that died
#: never reports; the bag is closed after this).
RECORDER_FINISH_TIMEOUT = 5.0
REFERENCE_TYPE = "trajectory_msgs/msg/JointTrajectory"
REPORT_TYPE = "diagnostic_msgs/msg/DiagnosticStatus"

#: Node -> ``python -m`` arguments that start it.
MODULES = {
    nodes.PLANT: ["motor_sim.ros.plant_node"],
    nodes.VOLTAGE_SOURCE: ["motor_sim.ros.voltage_source_node"],
    nodes.REFERENCE: ["controllers.ros.reference_node"],
    "pid_controller": ["controllers.ros.controller_node", "pid"],
    "smc_controller": ["controllers.ros.controller_node", "smc"],
    "arsmc_controller": ["controllers.ros.controller_node", "arsmc"],
    "lti_controller": ["controllers.ros.controller_node", "lti"],
    "bond_graph_controller": ["controllers.ros.controller_node", "bond_graph"],
    "custom_controller": ["controllers.ros.controller_node", "custom"],  # controllers.custom
    RECORDER_NODE: ["servo_sim.recording.recorder_node"],
}


def published_signals(spec: ControllerSpec) -> dict[str, str]:
    """Law signal -> published name, in message order, of what ``/<node>/signals`` carries."""
    return default_signals(spec.kind, spec.gains)


def plant_and_drivers(exp: Experiment) -> list[str]:
    """The nodes of a run of ``exp`` that publish, report and take parameters: the plant and
    its drivers (the recorder waits for their publication reports)."""
    return [nodes.PLANT, *exp.driver_nodes]


def recorded_topics(
    exp: Experiment, plant_outputs: tuple[str, ...], ros: bool = True
) -> dict[str, str]:
    """Topic -> message type of everything a run of ``exp`` records (the in-process loop has
    no watchdog, hence no /diagnostics)."""
    names = [topics.CLOCK, topics.JOINT_STATES, topics.VOLTAGE, topics.VOLTAGE_COMMAND]
    if ros:
        names.append(topics.DIAGNOSTICS)
    if "tach_voltage" in plant_outputs:
        names.append(topics.TACH_VOLTAGE)
    if "current" in plant_outputs:
        names.append(topics.CURRENT)
    if exp.plant_settings.load_torque_profile:
        names.append(topics.APPLIED_LOAD_TORQUE)
    types = {t: topics.MESSAGE_TYPES[t] for t in names}
    if exp.closed_loop:
        types[REFERENCE] = REFERENCE_TYPE
        for spec in exp.controllers:
            if published_signals(spec):
                types[topics.controller_signals(spec.node)] = topics.SIGNALS_TYPE
    if exp.events:
        types[topics.EVENTS] = topics.MESSAGE_TYPES[topics.EVENTS]
    types[topics.PUBLICATION_REPORT] = REPORT_TYPE
    return types


def node_parameters(
    exp: Experiment, bag: Path, plant_outputs: tuple[str, ...], observers: int = 0
) -> dict[str, dict[str, Any]]:
    """Parameters of every node of the run (what ``DIR/params/<node>.yaml`` holds).

    ``observers`` subscribers of every topic besides the recorder (a live view, a bridge) are
    waited for too, so one of them matched early cannot stand in for a missing controller.
    """
    plant = dict(exp.plant_params)
    plant["model_file"] = str(Path(exp.plant_settings.model_file).resolve())
    # /motor/state goes to the voltage source, or to every controller and the reference
    # generator; the recorder takes its rows from /motor/state/batch (the plant waits for it).
    plant["wait_for_state_subscribers"] = len(exp.controllers) + 1 if exp.closed_loop else 1
    params_of: dict[str, dict[str, Any]] = {nodes.PLANT: plant}
    if exp.closed_loop:
        assert exp.reference is not None
        params_of[nodes.REFERENCE] = {
            "profile": exp.reference.text,
            "quantity": exp.reference.quantity,
            "duration": exp.duration,
            "wait_for_subscribers": len(exp.controllers) + 1 + observers,
        }
        for spec in exp.controllers:
            params_of[spec.node] = {**spec.gains, "wait_for_subscribers": 2 + observers}
    else:
        params_of[nodes.VOLTAGE_SOURCE] = {
            "profile": yaml_text(exp.voltage_spec),
            "wait_for_subscribers": 2 + observers,
        }
    realtime = exp.plant_settings.timing_mode == "realtime"
    for node, params in params_of.items():
        if observers:  # every output waits for them beside the recorder, not instead of it
            params["wait_for_observers"] = observers
        if realtime and node != nodes.PLANT:
            params["skip_stale_steps"] = True
        if exp.events_for(node) and node != nodes.PLANT:
            params["events"] = to_parameter(exp.events_for(node))
    recorded = recorded_topics(exp, plant_outputs)
    extra = [t for t in recorded if t not in topics.MESSAGE_TYPES]
    params_of[RECORDER_NODE] = {
        "output": str(bag),
        "topics": list(recorded),
        "wait_for": plant_and_drivers(exp),
        "finish_timeout": RECORDER_FINISH_TIMEOUT,
        "state_topic": topics.STATE,
        # in rows (motor_sim.ros.batches): one delivery to the recorder per 20 steps, not each
        "batched_topics": [topics.STATE, *[t for t in recorded if t.endswith("/signals")]],
    }
    if extra:
        params_of[RECORDER_NODE]["extra_topics"] = extra
        params_of[RECORDER_NODE]["topic_types"] = [recorded[t] for t in extra]
    return params_of
