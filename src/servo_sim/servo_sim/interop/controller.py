"""A python-control LTI system as the gains of servo-sim's ``lti`` controller.

``controllers: [{type: lti, gains: lti_gains(C, period)}]`` in an experiment runs ``C`` as the
``lti_controller`` node (or in-process), the same law and node shell as PID, SMC and ARSMC.
"""

from __future__ import annotations

import math
from typing import Any

import control
import numpy as np


def lti_gains(
    system: control.LTI,
    sample_time: float,
    feedback: str = "theta",
    method: str = "tustin",
    u_min: float = -math.inf,
    u_max: float = math.inf,
) -> dict[str, Any]:
    """The ``lti`` gains of a continuous SISO ``control.TransferFunction`` or ``StateSpace``
    (error in, command out), as float ROS parameter values."""
    if not system.issiso():
        raise ValueError(
            f"system: the controller must be SISO, got {system.ninputs} inputs, "
            f"{system.noutputs} outputs"
        )
    if not system.isctime(strict=True):
        raise ValueError("system: give the continuous-time C(s); it is discretised at sample_time")
    tf = control.tf(system)
    num = np.atleast_1d(np.squeeze(tf.num_array[0, 0])).astype(float)
    den = np.atleast_1d(np.squeeze(tf.den_array[0, 0])).astype(float)
    return {
        "numerator": [float(v) for v in num],
        "denominator": [float(v) for v in den],
        "sample_time": float(sample_time),
        "method": method,
        "feedback": feedback,
        "u_min": float(u_min),
        "u_max": float(u_max),
    }
