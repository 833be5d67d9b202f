"""python-control interoperability: the plant as ``StateSpace`` / ``nlsys``, runs as
``TimeResponseData``, and python-control LTI systems as servo-sim controllers.

``plant`` exports models, ``runs`` converts recorded runs, ``controller`` turns a python-control
system into the gains of the ``lti`` controller (``controllers.lti``, hosted by the same
controller node as PID, SMC and ARSMC). See docs/interop.md.
"""

from servo_sim.interop.controller import lti_gains
from servo_sim.interop.plant import equations_of, nonlinear_system, state_space
from servo_sim.interop.runs import time_response

__all__ = ["equations_of", "lti_gains", "nonlinear_system", "state_space", "time_response"]
