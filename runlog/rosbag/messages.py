"""The run's quantities as ROS 2 Jazzy messages (rosbags' typestore): poses, transforms,
velocities, markers and diagnostics, in metres and REP 103 yaw.

Pure: values in, typestore messages out (serialised by :func:`bus.ros2.messages.encode`). Every pose
arrives here already in the ROS 2 frame (:meth:`swarm.ros2_frame.FrameMap.to_ros`: metres,
yaw = 0 along +x); a stamp is ns since the Unix epoch.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from bus.ros2.messages import TYPESTORE

__all__ = [
    "DIAGNOSTIC_ARRAY",
    "MARKER_ARRAY",
    "POSE_STAMPED",
    "TF_MESSAGE",
    "TWIST_STAMPED",
    "WORLD",
    "Link",
    "RosPose",
    "diagnostics",
    "formation_markers",
    "header",
    "link_colour",
    "pose_stamped",
    "tf_message",
]

WORLD = "world"
"""The fixed frame every pose, transform and marker is in."""

POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"

_T = TYPESTORE.types
_Marker: Any = _T["visualization_msgs/msg/Marker"]
_EMPTY = np.zeros(0, dtype=np.uint8)

RosPose = tuple[float, float, float]
"""x, y (m) and yaw (rad, REP 103) in the world frame."""

Link = tuple[RosPose, RosPose, float]
"""Two robots' poses (m) and their distance (the config's unit)."""

ROBOT_RGBA = (0x3F / 255, 0xA9 / 255, 0xF5 / 255, 1.0)
LEADER_RGBA = (0xFF / 255, 0x8C / 255, 0x1A / 255, 1.0)
DISC_RGBA = (0.25, 0.66, 0.96, 0.5)
OBSTACLE_RGBA = (0.85, 0.2, 0.2, 1.0)
_RIM = 64
"""Segments of a sensing disc's rim."""


def _time(ns: int) -> Any:
    sec, nsec = divmod(ns, 1_000_000_000)
    return _T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)


def header(ns: int, frame_id: str = WORLD) -> Any:
    return _T["std_msgs/msg/Header"](stamp=_time(ns), frame_id=frame_id)


def _pose(p: RosPose) -> Any:
    x, y, yaw = p
    return _T["geometry_msgs/msg/Pose"](
        position=_T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
        orientation=_T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                        w=math.cos(yaw / 2)))


def pose_stamped(ns: int, p: RosPose) -> Any:
    return _T[POSE_STAMPED](header=header(ns), pose=_pose(p))


def tf_message(ns: int, frames: Iterable[tuple[str, RosPose]]) -> Any:
    """``world`` → each named frame (a robot's or a virtual leader's body frame)."""
    vec, quat = _T["geometry_msgs/msg/Vector3"], _T["geometry_msgs/msg/Quaternion"]
    return _T[TF_MESSAGE](transforms=[
        _T["geometry_msgs/msg/TransformStamped"](
            header=header(ns), child_frame_id=name,
            transform=_T["geometry_msgs/msg/Transform"](
                translation=vec(x=x, y=y, z=0.0),
                rotation=quat(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))))
        for name, (x, y, yaw) in frames])


def _rgba(c: tuple[float, float, float, float]) -> Any:
    return _T["std_msgs/msg/ColorRGBA"](r=c[0], g=c[1], b=c[2], a=c[3])


def link_colour(d: float, r_d: float, band: float) -> tuple[float, float, float, float]:
    """A bonded link's colour by its distance to r_d: green at r_d, yellow at the band's
    edge (r_d ± band), red at twice the band and beyond."""
    f = min(abs(d - r_d) / (2 * band), 1.0)
    return (min(2 * f, 1.0), min(2 * (1 - f), 1.0), 0.0, 1.0)


def _marker(ns: int, frame: str, space: str, mid: int, kind: int, pose: RosPose,
            scale: tuple[float, float, float], rgba: tuple[float, float, float, float], *,
            locked: bool = False, points: Sequence[Any] = (), colours: Sequence[Any] = ()
            ) -> Any:
    return _Marker(
        header=header(ns, frame), ns=space, id=mid, type=kind, action=_Marker.ADD,
        pose=_pose(pose), scale=_T["geometry_msgs/msg/Vector3"](x=scale[0], y=scale[1],
                                                                z=scale[2]),
        color=_rgba(rgba), lifetime=_T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
        frame_locked=locked, points=list(points), colors=list(colours), texture_resource="",
        texture=_T["sensor_msgs/msg/CompressedImage"](header=header(0, ""), format="",
                                                     data=_EMPTY),
        uv_coordinates=[], text="", mesh_resource="",
        mesh_file=_T["visualization_msgs/msg/MeshFile"](filename="", data=_EMPTY),
        mesh_use_embedded_materials=False)


def formation_markers(ns: int, robots: Sequence[int], leaders: Sequence[int],
                      links: Sequence[Link], *, size: float, sensing: float, r_d: float,
                      band: float, obstacles: Sequence[Sequence[RosPose]] = ()) -> Any:
    """One scene: an arrow along the heading for each robot (blue) and virtual leader
    (orange) and the rim of each robot's sensing disc, radius R_s (``sensing``, m), frame-locked in
    their own frames (``robot<i>``, ``leader<l>``: they move with ``/tf``), and the links
    between robots within R_s, in ``world``, coloured by :func:`link_colour`; each obstacle's
    outline (``obstacles``: closed polygons in ``world``), red. ``size``: r_d in metres (an
    arrow is half of it long)."""
    arrow = (size / 2, size / 12, size / 12)
    here = (0.0, 0.0, 0.0)
    out = [_marker(ns, f"robot{i}", "robots", i, _Marker.ARROW, here, arrow, ROBOT_RGBA,
                   locked=True) for i in robots]
    out += [_marker(ns, f"leader{lid}", "leaders", lid, _Marker.ARROW, here, arrow,
                    LEADER_RGBA, locked=True) for lid in leaders]
    point = _T["geometry_msgs/msg/Point"]
    rim = [point(x=sensing * math.cos(a), y=sensing * math.sin(a), z=0.0)
           for a in (math.tau * k / _RIM for k in range(_RIM + 1))]
    out += [_marker(ns, f"robot{i}", "sensing", i, _Marker.LINE_STRIP, here,
                    (size / 50, 0.0, 0.0), DISC_RGBA, locked=True, points=rim) for i in robots]
    pts, cols = [], []
    for a, b, d in links:
        c = _rgba(link_colour(d, r_d, band))
        pts += [point(x=a[0], y=a[1], z=0.0), point(x=b[0], y=b[1], z=0.0)]
        cols += [c, c]
    links_marker = _marker(ns, WORLD, "links", 0, _Marker.LINE_LIST, here,
                           (size / 25, 0.0, 0.0), (1.0, 1.0, 1.0, 1.0), points=pts,
                           colours=cols)
    if not links:  # no pair within R_s: the links drawn before must go
        links_marker.action = _Marker.DELETE
    out.append(links_marker)
    out += [_marker(ns, WORLD, "obstacles", k, _Marker.LINE_STRIP, here, (size / 20, 0.0, 0.0),
                    OBSTACLE_RGBA, points=[point(x=p[0], y=p[1], z=0.0) for p in ring])
            for k, ring in enumerate(obstacles)]
    return _T[MARKER_ARRAY](markers=out)


OK, WARN, ERROR = 0, 1, 2
"""diagnostic_msgs/msg/DiagnosticStatus levels."""


def diagnostics(ns: int, level: int, name: str, message: str, hardware_id: str,
                values: Iterable[tuple[str, str]]) -> Any:
    """A DiagnosticArray of one status (``level`` OK, WARN or ERROR)."""
    kv = _T["diagnostic_msgs/msg/KeyValue"]
    status = _T["diagnostic_msgs/msg/DiagnosticStatus"](
        level=level, name=name, message=message, hardware_id=hardware_id,
        values=[kv(key=k, value=v) for k, v in values])
    return _T[DIAGNOSTIC_ARRAY](header=header(ns, ""), status=[status])



