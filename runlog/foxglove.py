"""Foxglove well-known schemas (JSON encoding) and builders for the messages that use them.

The schemas are Foxglove's own, as published: ``runlog/foxglove_schemas/`` holds the JSON
schemas of the npm package ``@foxglove/schemas`` 1.2.0 (the version Foxglove Studio 1.48 is
built with) byte for byte, and a log embeds those bytes. The schema *names* are Foxglove's
(``foxglove.FrameTransforms``, ``foxglove.PoseInFrame``, ``foxglove.SceneUpdate``), so the 3D
panel recognises the channels. The builders below fill every field those schemas define;
``tests/runlog/test_foxglove_schemas.py`` validates what they build against them.

Units: Foxglove reads lengths in metres. The builders take metres; :mod:`runlog.derive`
converts from the config's length unit.

Heading. Eq. (1) puts θ = 0 along +y, with R(θ) = [-sin θ, cos θ]; a Foxglove pose's
identity orientation points along +x. The yaw about z that makes the pose arrow point along
the direction of motion is therefore θ + π/2.
"""

from __future__ import annotations

import math
from importlib import resources
from typing import Any

from swarm.wire.codec import decode_any

__all__ = [
    "FRAME_TRANSFORMS",
    "LINE_LIST",
    "POSE_IN_FRAME",
    "SCENE_UPDATE",
    "SCHEMAS",
    "SCHEMA_DATA",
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


def _vendored(name: str) -> bytes:
    return (resources.files(__package__) / "foxglove_schemas" / f"{name}.json").read_bytes()


SCHEMA_DATA: dict[str, bytes] = {
    name: _vendored(name) for name in (FRAME_TRANSFORMS, POSE_IN_FRAME, SCENE_UPDATE)
}
"""Each schema's bytes as published (what a log embeds)."""
SCHEMAS: dict[str, dict[str, Any]] = {n: decode_any(b) for n, b in SCHEMA_DATA.items()}
"""The same, parsed."""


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
