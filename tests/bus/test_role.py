"""The Role's receiving side (bus.role): one check for every subscription, the raw one included.

On the in-process bus (bus.testing), which delivers synchronously, so each put's fate is known
when ``put`` returns. The forgeries are those of a wrong insider with robot 2's credentials:
the router lets it publish on robot 2's keys, so only the receivers' checks stand between its
payloads and a role (or the recorder's log).
"""

from __future__ import annotations

import copy
import io
from typing import Any

from bus.role import Refusal, Role
from bus.testing import LoopbackBus
from swarm.config.model import Config, parse_config
from swarm.wire import codec
from swarm.wire.keys import Keys
from swarm.wire.messages import Event, EventKind, Message, Pose, WorldClock

KEYS = Keys("t")


def _config(paper_dict: dict[str, Any], **extra: Any) -> Config:
    data = copy.deepcopy(paper_dict) | extra
    data["robots"] = [{"id": i, "start": [100.0 * i, 0.0, 0.0]} for i in (1, 2, 3)]
    data["leaders"] = []
    return parse_config(data)


def _pose(i: int, tick: int, t: float = 0.0) -> bytes:
    return codec.encode(Pose(id=i, tick=tick, t=t, x=0.0, y=0.0, theta=0.0))


class _Heard:
    """What a raw subscriber and a typed subscriber of the same Role were handed."""

    def __init__(self, role: Role) -> None:
        self.raw: list[tuple[str, Message | None, str | None]] = []
        self.typed: list[Pose] = []
        role.subscribe_raw(KEYS.everything, lambda topic, _payload, msg, why, _stamp:
                           self.raw.append((topic, msg, why)))
        role.subscribe(KEYS.all_poses, Pose, self.typed.append)


def test_the_raw_subscription_refuses_what_every_role_refuses(paper_dict: dict[str, Any]):
    cfg = _config(paper_dict)
    bus = LoopbackBus()
    role = Role("recorder", 0, cfg, KEYS, bus.link())
    heard = _Heard(role)
    own = KEYS.pose((0, 0), 2)  # robot 2's key: its credentials may publish here
    bus.put(own, _pose(3, 5))                   # says it is robot 3
    bus.put(own, _pose(2, cfg.steps + 1))       # a tick past the run's end
    bus.put(own, b'{"id": 2, "tick": "x"}')     # not a Pose
    bus.put(KEYS.pose((0, 0), 9), _pose(9, 5))  # a robot the run does not have
    bus.put(own, _pose(2, 5))                   # the one genuine pose
    bus.put(KEYS.key("no/such/key"), b"{}")     # no known shape: nothing to check it against
    refused = [(topic, why) for topic, msg, why in heard.raw if why is not None]
    assert [topic for topic, _ in refused] == ["pose/0/0/2"] * 3 + ["pose/0/0/9"]
    assert "Pose of id 3 on the key of id 2" in refused[0][1]
    assert f"tick {cfg.steps + 1} is beyond the run's last ({cfg.steps})" in refused[1][1]
    assert "not a Pose" in refused[2][1]
    passed = [(topic, msg) for topic, msg, why in heard.raw if msg is not None]
    assert passed == [("pose/0/0/2", Pose(id=2, tick=5, t=0.0, x=0.0, y=0.0, theta=0.0))]
    assert ("no/such/key", None, None) in heard.raw
    assert heard.typed == [msg for _, msg in passed]  # the typed subscription: the same verdicts
    # Each refusal is counted once per subscription that heard it, by key and reason.
    assert role.refusals == {("pose/0/0/2", Refusal.WRONG_ID): 2,
                             ("pose/0/0/2", Refusal.PAST_END): 2,
                             ("pose/0/0/2", Refusal.UNDECODABLE): 2,
                             ("pose/0/0/9", Refusal.UNKNOWN_ID): 2}
    assert role.malformed == 8


def test_refusals_are_logged_by_key_and_reason_at_most_once_a_second(
        paper_dict: dict[str, Any]):
    cfg = _config(paper_dict)
    bus = LoopbackBus()
    role = Role("recorder", 0, cfg, KEYS, bus.link())
    role.subscribe_raw(KEYS.everything, lambda *_: None)
    for tick in range(60):
        bus.put(KEYS.pose((0, 0), 2), _pose(3, tick))
    bus.put(KEYS.clock, codec.encode(WorldClock(tick=cfg.steps + 7, t=0.0, live=[],
                                                final=True)))
    out = io.StringIO()
    role.log_refusals(out)
    lines = out.getvalue().splitlines()
    assert lines == [
        "recorder 0: refused 60 on pose/0/0/2 (wrong id for its key): "
        "pose/0/0/2: Pose of id 3 on the key of id 2",
        f"recorder 0: refused 1 on world/clock (tick past the run's end): world/clock: tick "
        f"{cfg.steps + 7} is beyond the run's last ({cfg.steps})"]
    bus.put(KEYS.pose((0, 0), 2), _pose(3, 61))
    role.log_refusals(out)  # within the second: nothing more
    assert out.getvalue().splitlines() == lines
    role.log_refusals(out, force=True)  # only what is new since the last report
    assert out.getvalue().splitlines()[2:] == [
        "recorder 0: refused 1 on pose/0/0/2 (wrong id for its key): "
        "pose/0/0/2: Pose of id 3 on the key of id 2"]


def test_the_raw_subscription_passes_the_same_fault_gates(paper_dict: dict[str, Any]):
    """Agent 1 on the side of {1, 2} of a partition from 1 s to 2 s: robot 3's pose does not
    reach it through either subscription while the partition lasts."""
    cfg = _config(paper_dict, faults=[{"at": 1.0, "kind": "partition", "duration": 1.0,
                                       "groups": [[1, 2], [3]]}])
    bus = LoopbackBus()
    heard = _Heard(Role("agent", 1, cfg, KEYS, bus.link()))
    for t in (0.5, 1.5, 2.5):
        bus.put(KEYS.pose((0, 0), 3), _pose(3, round(t / cfg.run.dt), t))
    assert [msg.t for _, msg, _ in heard.raw if msg is not None] == [0.5, 2.5]
    assert [msg.t for msg in heard.typed] == [0.5, 2.5]


def test_refusals_are_published_as_events_at_most_once_a_second_apart_from_the_log(
        paper_dict: dict[str, Any]):
    cfg = _config(paper_dict)
    bus = LoopbackBus()
    role = Role("agent", 1, cfg, KEYS, bus.link())
    role.subscribe(KEYS.all_poses, Pose, lambda _: None)
    events: list[Event] = []
    bus.link().subscribe(KEYS.event("agent", 1),
                         lambda key, payload: events.append(codec.decode(Event, payload, key)))
    for tick in range(60):
        bus.put(KEYS.pose((0, 0), 2), _pose(3, tick))
    role.report_malformed(5, 0.5)
    assert [(e.kind, e.tick, e.detail) for e in events] == [
        (EventKind.MALFORMED, 5, "60 refused like this: pose/0/0/2: Pose of id 3 on the key "
                                 "of id 2")]
    bus.put(KEYS.pose((0, 0), 2), _pose(3, 61))
    role.report_malformed(6, 0.6)  # within the second: nothing more
    assert len(events) == 1
    out = io.StringIO()
    role.log_refusals(out)  # the log has its own report: all 61, not only what is new
    assert out.getvalue().startswith("agent 1: refused 61 on pose/0/0/2 (wrong id")
