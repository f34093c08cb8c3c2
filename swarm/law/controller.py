"""A user's controller: the function ``[controller]`` names, loaded, checked and called.

The interface (``docs/controllers.md``)::

    def control(robot, neighbours, reference, params) -> (u, omega) | (u, omega, extras)

``robot`` is a :class:`Robot` (``.id .tick .t .x .y .theta``: its sensed pose, in the
config's frame and length unit, θ = 0 along +y as in eq. (1)), ``neighbours`` a tuple of
:class:`Neighbour` (``.id .x .y .theta``) within R_s in id order, ``reference`` its virtual
leader's :class:`swarm.law.control.Reference` (``.x .y .theta .u .omega``) or None, and
``params`` the read-only mapping of ``[controller.params]`` over the defaults its module
declares in ``PARAMS`` (a module without ``PARAMS`` takes none). ``extras`` maps names to
numbers. It is called by :func:`swarm.law.control.control_step`, like the paper's law.

:func:`load_controller` imports it once and checks it (the function, its signature, the
params it takes, and its module's own ``check(params)`` if it has one, whose ValueError
"name: why" becomes ``controller.params.name: why``), one line per problem;
:meth:`Controller.command` calls it and turns what goes wrong (it raises, returns NaN
or a non-number or another arity, takes longer than its ``budget``) into a fault: the
command is a stop and the fault is described, never raised.
No numpy here (the agent's law); the user's module may load what it likes.
"""

from __future__ import annotations

import difflib
import importlib
import importlib.util
import inspect
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from numbers import Real
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, NamedTuple

from swarm.config.controller import ControllerConfig
from swarm.law.control import wrap
from swarm.wire.messages import LIMIT

if TYPE_CHECKING:
    from swarm.law.control import Reference
    from swarm.law.params import Field

__all__ = ["OVERRAN", "Controller", "ControllerError", "Neighbour", "Outcome", "Robot",
           "load_controller", "toward", "within"]


OVERRAN = "overran its budget"
"""How a fault of a call over its budget is described (``swarm replay --verify`` reads it)."""


class ControllerError(Exception):
    """A controller that cannot be run: the message is one line naming the field."""


class Robot(NamedTuple):
    """The robot being controlled, at this tick: its id, tick, time (s) and sensed pose."""

    id: int
    tick: int
    t: float
    x: float
    y: float
    theta: float


class Neighbour(NamedTuple):
    """A peer within R_s: its id and pose (the one it published for this tick)."""

    id: int
    x: float
    y: float
    theta: float


class Outcome(NamedTuple):
    """What one call gave: (u, ω) (zero after a fault), the neighbours' positions in the
    peers given, whether one is within c, the extras, and the fault ("" if none)."""

    u: float
    omega: float
    near: list[int]
    collision: bool
    extras: tuple[tuple[str, float], ...]
    fault: str


def _frozen(value: Any) -> Any:
    """A parameter as the controller sees it: lists as tuples, tables read-only."""
    if isinstance(value, list):
        return tuple(_frozen(v) for v in value)
    if isinstance(value, dict):
        return MappingProxyType({k: _frozen(v) for k, v in value.items()})
    return value


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int | float):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list | tuple):
        return "list"
    return "table" if isinstance(value, dict) else "any"


def _params(c: ControllerConfig, declared: Any) -> MappingProxyType[str, Any]:
    """``[controller.params]`` over the defaults ``declared`` (the module's ``PARAMS``)."""
    where = f"controller {c.function}"
    if declared is None:
        if c.params:
            first = sorted(c.params)[0]
            raise ControllerError(f"controller.params.{first}: {where} takes no parameters "
                                  "(its module declares no PARAMS)")
        return MappingProxyType({})
    if not isinstance(declared, Mapping) or not all(isinstance(k, str) for k in declared):
        raise ControllerError(f"controller.function: {where}: its module's PARAMS is not a "
                              "mapping of names to defaults")
    merged = dict(declared)
    for key, value in c.params.items():
        if key not in declared:
            close = difflib.get_close_matches(key, list(declared), n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise ControllerError(f"controller.params.{key}: not a parameter of {where}"
                                  f"{hint}; it takes {', '.join(sorted(declared)) or 'none'}")
        want = _kind(declared[key])
        if want != "any" and _kind(value) != want:
            raise ControllerError(f"controller.params.{key}: {value!r} is not a {want}, as "
                                  f"its default {declared[key]!r} is")
        if want == "number" and isinstance(declared[key], float):
            value = float(value)
        merged[key] = value
    return MappingProxyType({k: _frozen(v) for k, v in merged.items()})


def _module(c: ControllerConfig) -> Any:
    """The controller's module, imported (a file under a name of its own)."""
    src = c.source
    try:
        if not c.is_file:
            return importlib.import_module(src.module)
        name = f"swarm_controller_{src.sha256[:16]}_{src.module}"
        if name in sys.modules:
            return sys.modules[name]
        spec = importlib.util.spec_from_file_location(name, src.path)
        if spec is None or spec.loader is None:
            raise ControllerError(f"controller.function: {src.path} is not a Python file")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]
            raise
        return module
    except ControllerError:
        raise
    except Exception as err:  # the user's code, imported: whatever it raises is its fault
        raise ControllerError(f"controller.function: importing {src.path} raised "
                              f"{type(err).__name__}: {err}") from None


class Controller:
    """A user's controller, loaded and checked (:func:`load_controller`)."""

    def __init__(self, c: ControllerConfig) -> None:
        self.config = c
        self.name = c.function
        self.sha256 = c.source.sha256
        self.budget = c.budget
        module = _module(c)
        fn = getattr(module, c.name, None)
        if fn is None:
            close = difflib.get_close_matches(c.name, [n for n in dir(module)
                                                       if not n.startswith("_")], n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise ControllerError(f"controller.function: {c.source.path} has no {c.name!r}"
                                  f"{hint}")
        if not callable(fn):
            raise ControllerError(f"controller.function: {c.name!r} in {c.source.path} is "
                                  "not a function")
        try:
            inspect.signature(fn).bind(None, None, None, None)
        except TypeError:
            raise ControllerError(
                f"controller.function: {c.name}{inspect.signature(fn)} cannot be called as "
                f"{c.name}(robot, neighbours, reference, params)") from None
        except ValueError:
            pass  # a builtin without a signature: called and judged at run time
        self.fn: Callable[..., Any] = fn
        self.params = _params(c, getattr(module, "PARAMS", None))
        check = getattr(module, "check", None)
        if callable(check):
            try:
                check(self.params)
            except ValueError as err:  # the module's own one line on its params
                raise ControllerError(f"controller.params.{err}") from None

    def command(self, me: int, tick: int, t: float, pose: tuple[float, float, float],
                peer_ids: Sequence[int], peers: Sequence[Sequence[float]],
                ref: Reference | None, f: Field) -> Outcome:
        """Call the controller on robot ``me``'s inputs: the peers given (in id order) within
        R_s, with d the law's distance (:func:`swarm.law.gradient.pair_force`'s)."""
        x, y, th = pose
        near, nbrs, collision = within(pose, peer_ids, peers, f)
        start = time.perf_counter()
        try:
            out = self.fn(Robot(me, tick, t, x, y, th), nbrs, ref, self.params)
        except Exception as err:  # the user's code: whatever it raises stops this robot
            return self._fault(near, collision, f"raised {type(err).__name__}: {err}")
        took = time.perf_counter() - start
        if took > self.budget:
            return self._fault(near, collision,
                               f"{OVERRAN} of {self.budget * 1e3:g} ms per call")
        return self._checked(out, near, collision)

    def _checked(self, out: Any, near: list[int], collision: bool) -> Outcome:
        if not isinstance(out, tuple | list) or len(out) not in (2, 3):
            what = f"a {len(out)}-tuple" if isinstance(out, tuple | list) else type(out).__name__
            return self._fault(near, collision, f"returned {what}, not (u, omega) or "
                                                "(u, omega, extras)")
        for name, v in zip(("u", "omega"), out[:2], strict=False):
            if isinstance(v, bool) or not isinstance(v, Real):
                return self._fault(near, collision, f"returned {name} = {v!r}, not a number")
            if not abs(float(v)) <= LIMIT:
                return self._fault(near, collision, f"returned {name} = {v!r}" + (
                    f", beyond ±{LIMIT:g}, the wire's range" if math.isfinite(v) else ""))
        extras: tuple[tuple[str, float], ...] = ()
        if len(out) == 3:
            if not isinstance(out[2], Mapping):
                return self._fault(near, collision, "returned extras that are not a mapping")
            for k, v in out[2].items():
                if not isinstance(k, str) or isinstance(v, bool) or not isinstance(
                        v, Real) or not abs(float(v)) <= LIMIT:
                    return self._fault(near, collision, f"returned extras[{k!r}] = {v!r}, not "
                                                        "a finite number named by a string")
            extras = tuple(sorted((k, float(v)) for k, v in out[2].items()))  # numpy's too
        return Outcome(float(out[0]), float(out[1]), near, collision, extras, "")

    def _fault(self, near: list[int], collision: bool, why: str) -> Outcome:
        return Outcome(0.0, 0.0, near, collision, (), f"controller {self.name} {why}")


def within(pose: tuple[float, float, float], peer_ids: Sequence[int],
           peers: Sequence[Sequence[float]], f: Field
           ) -> tuple[list[int], tuple[Neighbour, ...], bool]:
    """The peers at (x, y, θ) a controller at ``pose`` is given: their positions in
    ``peers`` and :class:`Neighbour` (distance < R_s, with d as
    :func:`swarm.law.gradient.pair_force` has it), and whether one is within c."""
    x, y = pose[0], pose[1]
    near: list[int] = []
    nbrs: list[Neighbour] = []
    collision = False
    for n, p in enumerate(peers):
        dx, dy = x - p[0], y - p[1]
        d = math.sqrt(dx * dx + dy * dy)
        if d < f.R_s:
            near.append(n)
            nbrs.append(Neighbour(peer_ids[n], p[0], p[1], p[2]))
            collision = collision or d <= f.c
    return near, tuple(nbrs), collision


def toward(theta: float, vx: float, vy: float, k_omega: float) -> tuple[float, float]:
    """(u, ω) that follow a planar velocity (vx, vy) with a unicycle of heading ``theta``: u
    its component along the heading R(θ) = [-sin θ, cos θ] of eq. (1), ω = -k_ω times the
    heading's error to (vx, vy)'s direction, wrapped (zero where the velocity is zero).

    The usual way to run a single-integrator law ṗ_i = v_i on unicycles (as the examples
    do); in plain floats and ``math``, so it is exact on any CPU."""
    u = -vx * math.sin(theta) + vy * math.cos(theta)
    if vx == 0.0 and vy == 0.0:
        return u, 0.0
    return u, -k_omega * wrap(theta - math.atan2(-vx, vy))


def load_controller(c: ControllerConfig | None) -> Controller | None:
    """The controller ``[controller]`` names, imported and checked, or None (the paper's
    law); :class:`ControllerError` (one line naming the field) if it cannot run."""
    if c is None:
        return None
    try:
        return Controller(c)
    except ValueError as err:  # its source is gone since the config was read
        raise ControllerError(str(err)) from None
