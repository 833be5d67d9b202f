"""What to run: experiment files, their validation and the node topology of a run. Pure: no ROS.

The loader's public names are re-exported here, so ``from servo_sim.experiment import
load_experiment`` works.
"""

from servo_sim.experiment.loader import (
    CONTROLLER_KEYS,
    DESIGN_KEYS,
    PLANT_NODE,
    TOP_LEVEL_KEYS,
    ControllerSpec,
    Experiment,
    ReferenceSpec,
    experiment_from_mapping,
    load_experiment,
    load_experiments,
    yaml_text,
)

__all__ = [
    "CONTROLLER_KEYS",
    "DESIGN_KEYS",
    "PLANT_NODE",
    "TOP_LEVEL_KEYS",
    "ControllerSpec",
    "Experiment",
    "ReferenceSpec",
    "experiment_from_mapping",
    "load_experiment",
    "load_experiments",
    "yaml_text",
]
