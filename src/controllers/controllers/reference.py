"""Reference generator: ``theta_d`` (or ``omega_d``) profiles with analytic derivatives.

Wraps :func:`motor_sim.profiles.parse_profile` (step, ramp, sine, sums) so the controllers get
``theta_d, theta_d', theta_d''`` without numerical differentiation.
"""

from __future__ import annotations

from typing import Any

from controllers.base import NAN, Reference
from controllers.errors import ControllerConfigError
from motor_sim.profiles import ProfileError, parse_profile

QUANTITIES = ("theta", "omega")


class ReferenceGenerator:
    """``t -> Reference`` from a profile spec on ``theta_d`` (rad) or on ``omega_d`` (rad/s).

    For ``quantity="omega"`` (the PID speed loop) the profile is the speed: the Reference has
    ``theta = nan`` (no angle is implied), ``omega = value`` and ``accel = rate``.
    """

    def __init__(self, spec: Any, quantity: str = "theta", where: str = "reference") -> None:
        if quantity not in QUANTITIES:
            raise ControllerConfigError(
                f"quantity = {quantity!r}: must be one of {list(QUANTITIES)}"
            )
        self.quantity = quantity
        self.spec = spec
        self._profile = parse_profile(spec, where)

    def __call__(self, t: float) -> Reference:
        """The reference at time ``t`` (s)."""
        sample = self._profile(t)
        if self.quantity == "theta":
            return Reference(sample.value, sample.rate, sample.accel)
        return Reference(NAN, sample.value, sample.rate)


__all__ = ["QUANTITIES", "ProfileError", "ReferenceGenerator"]
