"""The config's ``[plant]`` and ``[ros2]`` tables: what the world drives, and how it reaches
ROS 2 robots over rmw_zenoh.

``[plant] kind = "sim"`` (default) integrates eq. (1); ``"ros2"`` drives real robots (or any
ROS 2 base) through their Zenoh router, in realtime mode at the wall clock only. The
``[ros2]`` names follow issue 19; every topic may name the robot by ``{id}``. Checked here:
each table on its own; :func:`ros2_problems` the relations to the rest of the config.
"""

from __future__ import annotations

import math
import re
from enum import StrEnum
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["CmdType", "OnForeign", "PlantConfig", "PlantKind", "PoseSource", "Ros2Config",
           "ros2_problems"]

_Positive = Annotated[float, Field(gt=0, allow_inf_nan=False, strict=True)]
_Finite = Annotated[float, Field(allow_inf_nan=False, strict=True)]

_ROS_NAME = re.compile(r"/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*")
"""A ROS 2 topic or namespace name once ``{id}`` is filled in (rcl's rules, without ``~``
and substitutions: tokens of letters, digits and ``_``, not starting with a digit)."""


class _Table(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PlantKind(StrEnum):
    SIM = "sim"
    """The simulated robots (:class:`simworld.plants.sim.SimPlant`)."""
    ROS2 = "ros2"
    """ROS 2 robots over rmw_zenoh (:mod:`simworld.plants.ros2`)."""


class PlantConfig(_Table):
    kind: PlantKind = PlantKind.SIM
    """Every robot's plant unless its ``[[robots]]`` entry names its own (``plant``)."""


class PoseSource(StrEnum):
    ODOM = "odom"
    """``nav_msgs/msg/Odometry`` on ``<namespace>/odom`` (a base's own odometry)."""
    POSE = "pose"
    """``geometry_msgs/msg/PoseStamped`` on ``<namespace>/pose`` (motion capture, e.g.
    ``vrpn_mocap``)."""

    @property
    def ros_type(self) -> str:
        return {"odom": "nav_msgs/msg/Odometry", "pose": "geometry_msgs/msg/PoseStamped"}[self]


class CmdType(StrEnum):
    AUTO = "auto"
    """Whichever of the two the robot's ``cmd_vel`` subscription takes, read from its ROS 2
    graph before the start (refused when it takes neither or both)."""
    TWIST = "geometry_msgs/msg/Twist"
    TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
    """Jazzy's TurtleBot 3 (``enable_stamped_cmd_vel: true``) and ``diff_drive_controller``
    since Jazzy."""


class OnForeign(StrEnum):
    """What a run does when a publisher not of this run appears on a robot's command topic."""

    YIELD = "yield"
    """The other node (a person's teleop) takes the robot over: the swarm sends it nothing
    until that publisher goes, then drives it again."""
    STOP = "stop"
    """The run stops (every robot sent zero velocity), exiting non-zero."""


class Ros2Config(_Table):
    """The robots' side. Lengths on the ROS 2 side are metres, angles radians, yaw = 0 along
    the frame's +x (REP 103); the config's own frame has θ = 0 along +y (eq. (1))."""

    connect: Annotated[list[str], Field(min_length=1)] = ["tcp/127.0.0.1:7447"]
    """Endpoints of the robots' Zenoh routers (a stock ``rmw_zenohd`` listens on 7447): one
    central router, or each robot's own; the bridge links to every one (a Zenoh peer)."""
    domain_id: Annotated[int, Field(ge=0, le=232, strict=True)] = 0
    """``ROS_DOMAIN_ID`` of the robots."""
    namespace: str = "/robot{id}"
    """Robot ``{id}``'s namespace; the default topics live under it."""
    pose: PoseSource = PoseSource.ODOM
    pose_topic: str | None = None
    """Default ``<namespace>/odom`` or ``<namespace>/pose``; relative names are under the
    namespace."""
    cmd_type: CmdType = CmdType.AUTO
    cmd_topic: str | None = None
    """Default ``<namespace>/cmd_vel``; relative names are under the namespace."""
    cmd_frame_id: str = "base_link"
    """``header.frame_id`` of a TwistStamped command."""
    metres_per_unit: _Positive = 1.0
    """Metres per config length unit (0.01 for the paper's centimetre configs)."""
    origin: tuple[_Finite, _Finite, _Finite] = (0.0, 0.0, 0.0)
    """Where the config's origin lies in the robots' frame: x, y (metres), and the angle
    (rad) of the config's +x axis from the robots' +x axis. Used with ``frame = "shared"``."""
    frame: Literal["shared", "start"] | None = None
    """``"shared"``: every robot's pose is in one frame (motion capture), mapped by
    ``origin``. ``"start"``: each robot's pose frame begins where it stands at its config
    start (odometry of a robot switched on at its mark). Default: "start" for
    ``pose = "odom"``, "shared" for ``pose = "pose"``."""
    node: Annotated[str, Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")] = "swarm_bridge"
    """The ROS 2 node the bridge shows as (``ros2 node list``)."""
    pose_timeout: _Positive = 10.0
    """Wall seconds to wait for every robot to be ready (its cmd topic subscribed as a type
    the bridge sends, its pose topic published, a first pose in) before the run may start."""
    jump_slack: _Positive = 0.2
    """A pose is implausible when it moved farther (or turned more) than the wheel limit
    allows in the time since the last one plus this many seconds."""
    shared: Annotated[bool, Field(strict=True)] = False
    """Other publishers on the robots' command topics are intended (a teleop beside the
    swarm): a run is not refused for one, and one appearing is only reported. Default: a
    robot whose command topic has a publisher not of this run is refused before the start,
    and one appearing during the run is met by ``on_foreign``."""
    on_foreign: OnForeign = OnForeign.YIELD
    """What the run does when a publisher not of this run appears on a robot's command topic
    (``shared`` false): ``"yield"`` hands that robot over until it goes, ``"stop"`` ends the
    run."""
    zenoh: dict[str, Any] = {}
    """Zenoh settings (json5 keys) for the session on the robots' router, e.g. its TLS or
    user/password if the lab has set them; never the run's."""
    require_safety: bool = False
    """Refuse a config with real robots and no ``[safety]`` (a lab that mandates a filter)."""

    @property
    def pose_frame(self) -> Literal["shared", "start"]:
        if self.frame is not None:
            return self.frame
        return "start" if self.pose is PoseSource.ODOM else "shared"

    def namespace_of(self, robot: int) -> str:
        ns = self.namespace.format(id=robot)
        return ns if ns.startswith("/") else f"/{ns}"

    def _topic(self, robot: int, given: str | None, default: str) -> str:
        name = (given if given is not None else default).format(id=robot)
        if name.startswith("/"):
            return name
        return f"{self.namespace_of(robot).rstrip('/')}/{name}"

    def pose_topic_of(self, robot: int) -> str:
        """The fully qualified topic robot ``robot``'s pose is read from."""
        return self._topic(robot, self.pose_topic, self.pose.value)

    def cmd_topic_of(self, robot: int) -> str:
        """The fully qualified topic robot ``robot``'s velocity command is sent on."""
        return self._topic(robot, self.cmd_topic, "cmd_vel")


def _name_problem(field: str, text: str) -> str | None:
    try:
        name = text.format(id=0)
    except (KeyError, IndexError, ValueError):
        return f"ros2.{field}: {text!r}: only {{id}} may be substituted"
    if name != "/" and not _ROS_NAME.fullmatch(name):
        return (f"ros2.{field}: {text!r} is not a ROS 2 name (tokens of letters, digits "
                "and _, separated by /, none starting with a digit)")
    return None


def ros2_problems(ros2: Ros2Config, *, source: str, realtime: bool, time_scale: float,
                  robot_ids: list[int]) -> list[str]:
    """What the ROS 2 plant needs of the rest of the config, one line per problem.
    ``robot_ids``: the robots driven over ROS 2 (none: no problem); ``source``: the field
    that makes them so (``plant.kind``, or the first ``robots[k].plant``)."""
    if not robot_ids:
        return []
    problems = []
    if not realtime:
        problems.append(f'{source}: "ros2" drives robots at the wall clock; it needs '
                        'run.mode = "realtime" (lockstep is for simulated robots)')
    if not math.isclose(time_scale, 1.0):
        problems.append(f"realtime.time_scale: {time_scale:g}: real robots run at the wall "
                        f'clock; {source} = "ros2" needs 1')
    fields = [("namespace", ros2.namespace), ("pose_topic", ros2.pose_topic),
              ("cmd_topic", ros2.cmd_topic)]
    problems += [p for f, text in fields if text is not None
                 and (p := _name_problem(f, text)) is not None]
    if problems:
        return problems
    for kind, topic_of in (("pose_topic", ros2.pose_topic_of), ("cmd_topic", ros2.cmd_topic_of)):
        topics = [topic_of(i) for i in robot_ids]
        if len(set(topics)) < len(topics):
            problems.append(f"ros2.{kind}: robots share a topic ({topics[0]}); name each "
                            "robot's by {id} or by its namespace")
    return problems
