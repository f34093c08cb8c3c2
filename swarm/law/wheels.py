"""The wheel transform of eq. (2) and its inverse, for Python floats or float64 arrays, and
the wheels' saturation.

No numpy here (an agent's one command is floats; :mod:`swarm.law.physics` passes arrays): the
same operations in the same order either way. Wheel speeds in rad/s, lengths in the
config's unit.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

__all__ = ["saturate", "unicycle_to_wheels", "wheels_to_unicycle"]

FloatOrArray = TypeVar("FloatOrArray", float, "NDArray[np.float64]")


def saturate(w: float, limit: float) -> float:
    """A wheel speed clipped to [-limit, limit], as a motor saturates.

    The world's (:func:`swarm.law.physics.wheel_step`); the safety filter plans with it.
    Clipping is monotone, so the sign of u (∝ ω_e - ω_d) is kept: the formation law still
    only moves a robot down the potential.
    """
    return min(max(w, -limit), limit)


def wheels_to_unicycle(w_left: FloatOrArray, w_right: FloatOrArray, r: float, L: float
                       ) -> tuple[FloatOrArray, FloatOrArray]:
    """Eq. (2): (u, ω) = (r/2 (ω_e - ω_d), -r/L (ω_e + ω_d)), left and right wheel speeds."""
    return r / 2 * (w_left - w_right), -r / L * (w_left + w_right)


def unicycle_to_wheels(u: FloatOrArray, omega: FloatOrArray, r: float, L: float
                       ) -> tuple[FloatOrArray, FloatOrArray]:
    """The inverse of eq. (2): ω_e = (u - Lω/2)/r, ω_d = (-u - Lω/2)/r."""
    half_turn = L * omega / 2
    return (u - half_turn) / r, (-u - half_turn) / r
