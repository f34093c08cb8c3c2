"""A learned policy's two halves, spelled once: what it observes, and the MLP that acts on it.

:func:`observe` is the observation layout (``docs/learning.md``): the one function the
training environment (:mod:`swarm.env`) and the deployed policy controller
(``examples/policy.py``) both call, on the arguments every controller is given
(:mod:`swarm.law.controller`), so training and deployment cannot disagree. :class:`Mlp` is
the network, its forward pass in plain floats with ``math.tanh`` (the C library's, never
numpy's CPU-dispatched kernels), summed left to right: the same command to the bit on any
CPU, and no numpy in the agent. :func:`load_policy` reads its weights file (JSON; its floats
round-trip exactly) and checks it, one line per problem.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

if TYPE_CHECKING:
    from swarm.law.control import Reference
    from swarm.law.controller import Neighbour, Robot

__all__ = ["LAYOUT", "Mlp", "PolicyError", "load_policy", "obs_size", "observe"]

LAYOUT = "swarm.policy.v1"
"""The name of :func:`observe`'s layout, recorded in every weights file."""

_OWN, _REF, _PER_NEIGHBOUR = 2, 7, 8


class PolicyError(Exception):
    """A weights file that cannot be run: the message is one line naming the file and field."""


def obs_size(k: int) -> int:
    """The length of :func:`observe`'s vector with ``k`` neighbour slots."""
    return _OWN + _REF + _PER_NEIGHBOUR * k


def observe(robot: Robot, neighbours: Sequence[Neighbour], reference: Reference | None,
            k: int, scale: float) -> list[float]:
    """Robot i's observation: ``obs_size(k)`` floats, everything relative to its sensed pose.

    Lengths are divided by ``scale`` (the config's r_d, in its length unit); "along" and
    "across" are a vector's components on the heading R(θ) = [-sin θ, cos θ] of eq. (1) and
    on R_n(θ) = [cos θ, sin θ] (eq. (18)'s), the robot's own frame:

    - ``[0:2]`` sin θ, cos θ of its sensed heading;
    - ``[2:9]`` its leader's reference: 1 (0 if it follows none, and zeros after), E_p of
      eq. (16) along and across, sin and cos of θ_rlv - θ, u_rlv / scale, ω_rlv;
    - ``[9:]`` ``k`` slots, the nearest neighbours within R_s first (ties in id order), each
      1 (0 for an empty slot, and zeros after), the offset p_j - p_i along and across,
      its distance minus one (d / scale - 1), the offset's unit vector times that (the
      pull toward d = scale: along, across), sin and cos of θ_j - θ.
    """
    s, c = math.sin(robot.theta), math.cos(robot.theta)
    out = [s, c]
    if reference is None:
        out += [0.0] * _REF
    else:
        ex, ey = reference.x - robot.x, reference.y - robot.y
        dth = reference.theta - robot.theta
        out += [1.0, (-ex * s + ey * c) / scale, (ex * c + ey * s) / scale, math.sin(dth),
                math.cos(dth), reference.u / scale, reference.omega]
    offsets = []
    for n in neighbours:
        dx, dy = n.x - robot.x, n.y - robot.y
        offsets.append((math.sqrt(dx * dx + dy * dy), dx, dy, n.theta - robot.theta))
    offsets.sort(key=lambda o: o[0])  # stable: equal distances stay in id order
    for d, dx, dy, dth in offsets[:k]:
        along, across = -dx * s + dy * c, dx * c + dy * s
        pull = (d / scale - 1.0) / d if d > 0.0 else 0.0
        out += [1.0, along / scale, across / scale, d / scale - 1.0, pull * along,
                pull * across, math.sin(dth), math.cos(dth)]
    out += [0.0] * (_PER_NEIGHBOUR * (k - min(k, len(offsets))))
    return out


class Mlp(NamedTuple):
    """A tanh network: ``layers`` of (W, b), W as rows (one per output); every layer tanh,
    the last scaled by ``action_scale`` to (u, ω). ``neighbours`` and ``scale`` are the
    layout's k and length scale it was trained with."""

    layers: tuple[tuple[tuple[tuple[float, ...], ...], tuple[float, ...]], ...]
    action_scale: tuple[float, float]
    neighbours: int
    scale: float

    def act(self, obs: Sequence[float]) -> tuple[float, float]:
        """(u, ω) for the observation ``obs``: x ← tanh(W x + b) per layer, sums left to
        right in plain floats."""
        x = list(obs)
        for w, b in self.layers:
            x = [math.tanh(sum((wij * xj for wij, xj in zip(row, x, strict=True)), bi))
                 for row, bi in zip(w, b, strict=True)]
        return x[0] * self.action_scale[0], x[1] * self.action_scale[1]

    def to_json(self) -> dict[str, Any]:
        """The weights file's document (:func:`load_policy` reads it back exactly)."""
        return {"layout": LAYOUT, "neighbours": self.neighbours, "scale": self.scale,
                "action_scale": list(self.action_scale),
                "layers": [{"W": [list(r) for r in w], "b": list(b)} for w, b in self.layers]}


def _floats(where: str, v: Any, n: int) -> tuple[float, ...]:
    if not isinstance(v, list) or len(v) != n:
        got = f"{len(v)} numbers" if isinstance(v, list) else type(v).__name__
        raise PolicyError(f"{where}: {got}, not {n} numbers")
    for x in v:
        if isinstance(x, bool) or not isinstance(x, int | float):
            raise PolicyError(f"{where}: {x!r} is not a number")
        if not math.isfinite(x):
            raise PolicyError(f"{where}: {x!r} is not a finite number")
    return tuple(float(x) for x in v)


def _policy(doc: Any, where: str) -> Mlp:
    if not isinstance(doc, dict):
        raise PolicyError(f"{where}: not a JSON object")
    if doc.get("layout") != LAYOUT:
        raise PolicyError(f"{where}: layout: {doc.get('layout')!r}, not {LAYOUT!r}")
    k, scale = doc.get("neighbours"), doc.get("scale")
    if isinstance(k, bool) or not isinstance(k, int) or k < 0:
        raise PolicyError(f"{where}: neighbours: {k!r} is not a count")
    if isinstance(scale, bool) or not isinstance(scale, int | float) or not scale > 0:
        raise PolicyError(f"{where}: scale: {scale!r} is not a positive length")
    action = _floats(f"{where}: action_scale", doc.get("action_scale"), 2)
    layers = doc.get("layers")
    if not isinstance(layers, list) or not layers:
        raise PolicyError(f"{where}: layers: not a list of layers")
    width = obs_size(k)
    built = []
    for n, layer in enumerate(layers):
        at = f"{where}: layers[{n}]"
        if not isinstance(layer, dict) or not isinstance(layer.get("W"), list):
            raise PolicyError(f"{at}: not an object with W and b")
        rows = layer["W"]
        if not rows:
            raise PolicyError(f"{at}.W: no rows")
        w = tuple(_floats(f"{at}.W[{i}]", r, width) for i, r in enumerate(rows))
        b = _floats(f"{at}.b", layer.get("b"), len(rows))
        built.append((w, b))
        width = len(rows)
    if width != 2:
        raise PolicyError(f"{where}: layers[{len(layers) - 1}]: {width} outputs, not 2 (u, ω)")
    return Mlp(tuple(built), (action[0], action[1]), k, float(scale))


def load_policy(path: Path) -> Mlp:
    """The policy of the weights file ``path``, checked: its layout, its layers' shapes
    (the first as wide as the layout's observation, the last two outputs), finite numbers;
    :class:`PolicyError`, one line, otherwise."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise PolicyError(f"{path}: {err.strerror or err}") from None
    except (UnicodeDecodeError, ValueError) as err:
        raise PolicyError(f"{path}: not a JSON weights file ({err})") from None
    return _policy(doc, str(path))
