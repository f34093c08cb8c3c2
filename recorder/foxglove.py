"""Foxglove well-known schemas (JSON encoding) and builders for the messages that use them.

The schema *names* must be exactly Foxglove's (``foxglove.FrameTransforms``,
``foxglove.PoseInFrame``, ``foxglove.SceneUpdate``) for the 3D panel to recognise a channel;
the fields are Foxglove's, every one present (Foxglove's generated JSON schemas mark them all
required). Only the primitives this project draws (lines) are spelled out in
``foxglove.SceneEntity``; its other primitive arrays are always empty.

Heading. Eq. (1) puts θ = 0 along +y, with R(θ) = [-sin θ, cos θ]; a Foxglove pose's
identity orientation points along +x. The yaw about z that makes the pose arrow point along
the direction of motion is therefore θ + π/2.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = [
    "FRAME_TRANSFORMS",
    "LINE_LIST",
    "POSE_IN_FRAME",
    "SCENE_UPDATE",
    "SCHEMAS",
    "WORLD_FRAME",
    "frame_transforms",
    "leader_frame",
    "line_entity",
    "pose_in_frame",
    "quaternion_from_theta",
    "robot_frame",
    "scene_update",
    "timestamp",
]

FRAME_TRANSFORMS = "foxglove.FrameTransforms"
POSE_IN_FRAME = "foxglove.PoseInFrame"
SCENE_UPDATE = "foxglove.SceneUpdate"
WORLD_FRAME = "world"
LINE_LIST = 2
"""foxglove.LineType.LINE_LIST: individual segments 0-1, 2-3, ..."""


def _obj(title: str, props: dict[str, Any], description: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {"title": title, "type": "object", "properties": props,
                           "required": list(props)}
    if description:
        out["description"] = description
    return out


def _numbers(*names: str) -> dict[str, Any]:
    return {n: {"type": "number"} for n in names}


def _time(title: str = "time") -> dict[str, Any]:
    return {
        "type": "object",
        "title": title,
        "properties": {
            "sec": {"type": "integer", "minimum": 0} if title == "time" else {"type": "integer"},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        "required": ["sec", "nsec"],
    }


def _array(items: dict[str, Any]) -> dict[str, Any]:
    return {"type": "array", "items": items}


_VECTOR3 = _obj("foxglove.Vector3", _numbers("x", "y", "z"))
_POINT3 = _obj("foxglove.Point3", _numbers("x", "y", "z"))
_QUATERNION = _obj("foxglove.Quaternion", _numbers("x", "y", "z", "w"))
_COLOR = _obj("foxglove.Color", _numbers("r", "g", "b", "a"))
_POSE = _obj("foxglove.Pose", {"position": _VECTOR3, "orientation": _QUATERNION})
_KEY_VALUE = _obj("foxglove.KeyValuePair", {"key": {"type": "string"},
                                            "value": {"type": "string"}})

_FRAME_TRANSFORM = _obj(
    "foxglove.FrameTransform",
    {
        "timestamp": _time(),
        "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"},
        "translation": _VECTOR3,
        "rotation": _QUATERNION,
    },
    "A transform between two reference frames in 3D space",
)

_LINE_PRIMITIVE = _obj(
    "foxglove.LinePrimitive",
    {
        "type": {"title": "foxglove.LineType", "enum": [0, 1, 2]},
        "pose": _POSE,
        "thickness": {"type": "number"},
        "scale_invariant": {"type": "boolean"},
        "points": _array(_POINT3),
        "color": _COLOR,
        "colors": _array(_COLOR),
        "indices": _array({"type": "integer", "minimum": 0}),
    },
    "A primitive representing a series of points connected by lines",
)

_UNUSED_PRIMITIVES = ("arrows", "cubes", "spheres", "cylinders", "triangles", "texts", "models")

_SCENE_ENTITY = _obj(
    "foxglove.SceneEntity",
    {
        "timestamp": _time(),
        "frame_id": {"type": "string"},
        "id": {"type": "string"},
        "lifetime": _time("duration"),
        "frame_locked": {"type": "boolean"},
        "metadata": _array(_KEY_VALUE),
        **{name: _array({"type": "object"}) for name in _UNUSED_PRIMITIVES[:4]},
        "lines": _array(_LINE_PRIMITIVE),
        **{name: _array({"type": "object"}) for name in _UNUSED_PRIMITIVES[4:]},
    },
    "A visual element in a 3D scene",
)

_SCENE_ENTITY_DELETION = _obj(
    "foxglove.SceneEntityDeletion",
    {
        "timestamp": _time(),
        "type": {"title": "foxglove.SceneEntityDeletionType", "enum": [0, 1]},
        "id": {"type": "string"},
    },
)

SCHEMAS: dict[str, dict[str, Any]] = {
    FRAME_TRANSFORMS: _obj(FRAME_TRANSFORMS, {"transforms": _array(_FRAME_TRANSFORM)},
                           "An array of FrameTransform messages"),
    POSE_IN_FRAME: _obj(
        POSE_IN_FRAME,
        {"timestamp": _time(), "frame_id": {"type": "string"}, "pose": _POSE},
        "A timestamped pose for an object or reference frame in 3D space",
    ),
    SCENE_UPDATE: _obj(
        SCENE_UPDATE,
        {"deletions": _array(_SCENE_ENTITY_DELETION), "entities": _array(_SCENE_ENTITY)},
        "An update to the entities displayed in a 3D scene",
    ),
}


def timestamp(ns: int) -> dict[str, int]:
    sec, nsec = divmod(max(0, ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def quaternion_from_theta(theta: float) -> dict[str, float]:
    """Rotation about z by yaw = θ + π/2 (eq. (1)'s heading onto Foxglove's +x arrow)."""
    half = (theta + math.pi / 2) / 2
    return {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)}


def robot_frame(i: int) -> str:
    return f"robot_{i}"


def leader_frame(lid: int) -> str:
    return f"leader_{lid}"


def _pose(x: float, y: float, theta: float) -> dict[str, Any]:
    return {"position": {"x": x, "y": y, "z": 0.0}, "orientation": quaternion_from_theta(theta)}


def frame_transforms(ns: int, frames: list[tuple[str, float, float, float]]) -> dict[str, Any]:
    """foxglove.FrameTransforms: each (child frame, x, y, θ) under the world frame."""
    ts = timestamp(ns)
    return {
        "transforms": [
            {
                "timestamp": ts,
                "parent_frame_id": WORLD_FRAME,
                "child_frame_id": child,
                "translation": {"x": x, "y": y, "z": 0.0},
                "rotation": quaternion_from_theta(theta),
            }
            for child, x, y, theta in frames
        ]
    }


def pose_in_frame(ns: int, x: float, y: float, theta: float) -> dict[str, Any]:
    return {"timestamp": timestamp(ns), "frame_id": WORLD_FRAME, "pose": _pose(x, y, theta)}


def line_entity(
    ns: int,
    entity_id: str,
    segments: list[tuple[tuple[float, float], tuple[float, float]]],
    color: tuple[float, float, float, float],
    thickness: float,
    metadata: dict[str, str] | None = None,
) -> dict[str, Any]:
    """A foxglove.SceneEntity with one LINE_LIST of the given segments, in the world frame."""
    points = [{"x": x, "y": y, "z": 0.0} for seg in segments for (x, y) in seg]
    r, g, b, a = color
    return {
        "timestamp": timestamp(ns),
        "frame_id": WORLD_FRAME,
        "id": entity_id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [{"key": k, "value": v} for k, v in (metadata or {}).items()],
        "arrows": [],
        "cubes": [],
        "spheres": [],
        "cylinders": [],
        "lines": [
            {
                "type": LINE_LIST,
                "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
                         "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                "thickness": thickness,
                "scale_invariant": True,
                "points": points,
                "color": {"r": r, "g": g, "b": b, "a": a},
                "colors": [],
                "indices": [],
            }
        ],
        "triangles": [],
        "texts": [],
        "models": [],
    }


def scene_update(entities: list[dict[str, Any]]) -> dict[str, Any]:
    return {"deletions": [], "entities": entities}
