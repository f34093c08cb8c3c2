"""The log's metadata records: each record's name, spelled here once, and its keys, typed (a
TypedDict per record whose keys are fixed; MCAP metadata is flat strings). The recorder and
``swarm log recover`` write them through these types; the tools read them through the
``*_of`` readers (a log of another writer, or of an older one, may lack a record or a key:
the readers give what is there, read with ``.get``)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TypedDict, cast

__all__ = ["CONFIG", "CONTROLLER", "OVERRIDES", "PLANT", "RECORDING", "RECORDING_END",
           "RECOVERY", "TIMING", "ControllerRecord", "PlantRecord", "RecordingEndRecord",
           "RecordingRecord", "RecoveryRecord", "controller_in", "recording_end_in",
           "recording_in", "time_base_ns"]

Metadata = Mapping[str, Mapping[str, str]]
"""A log's metadata records by name (:attr:`runlog.readout.LogReadout.metadata`)."""

RECORDING = "swarm.recording"
"""The run, its log's time base and units, the software: written when the recording starts
(:class:`RecordingRecord`)."""
RECORDING_END = "swarm.recording.end"
"""What the recorder counted and why it stopped: written when it finishes
(:class:`RecordingEndRecord`); absent from a log whose recorder was killed."""
CONFIG = "swarm.config"
"""The parsed config as dotted keys → values in the codec's encoding
(:func:`runlog.recording.config_metadata`)."""
PLANT = "swarm.plant"
"""Which robots are real and which virtual (:class:`PlantRecord`)."""
CONTROLLER = "swarm.controller"
"""A user controller's name, source and parameters (:class:`ControllerRecord`); absent for
the paper's law."""
OVERRIDES = "swarm.overrides"
"""The ``--set PATH=VALUE`` texts set on top of the config attachment (keys ``0``, ``1``, ...
in the order applied); absent when there were none."""
TIMING = "swarm.timing"
"""A realtime run's command timing (:meth:`swarm.analysis.timing.Timing.metadata`, its keys
per robot); absent in lockstep."""
RECOVERY = "swarm.recovery"
"""What ``swarm log recover`` salvaged, and from what (:class:`RecoveryRecord`)."""


class RecordingRecord(TypedDict, total=False):
    """The :data:`RECORDING` record."""

    run_id: str
    key_prefix: str
    mode: str
    log_time: str
    """``start_plus_sim_time_ns`` (lockstep) or ``wall_time_ns`` (realtime)."""
    log_time_base_ns: str
    """Lockstep: the recording's start (wall clock, whole second) that sim time is added to."""
    log_time_description: str
    publish_time: str
    length_unit: str
    units_raw: str
    units_3d: str
    metres_per_length_unit: str
    software_version: str
    zenoh_version: str
    config_file: str
    endpoint: str
    started_wall_ns: str


class RecordingEndRecord(TypedDict, total=False):
    """The :data:`RECORDING_END` record: the recorder's counts, as decimal strings."""

    samples: str
    malformed: str
    unknown_key: str
    liveliness: str
    ros2: str
    late: str
    messages_written: str
    stopped_by: str
    refused: str
    """The payloads the receiving role refused, by "topic (reason)", in the codec's encoding."""
    finished_wall_ns: str


class PlantRecord(TypedDict, total=False):
    """The :data:`PLANT` record: id lists in the codec's encoding."""

    real: str
    virtual: str


class ControllerRecord(TypedDict, total=False):
    """The :data:`CONTROLLER` record: what ``swarm replay --verify`` needs to find the code
    that ran and know it is the same."""

    function: str
    path: str
    sha256: str
    module: str
    params: str
    budget: str


class RecoveryRecord(TypedDict, total=False):
    """The :data:`RECOVERY` record of a recovered log."""

    source: str
    source_bytes: str
    readable_bytes: str
    source_finished: str
    stopped_reading: str
    messages: str
    damaged_parts: str
    messages_lost: str
    damage: str


MetadataRecord = (RecordingRecord | RecordingEndRecord | PlantRecord | ControllerRecord
                  | RecoveryRecord)
"""A record of fixed keys, as :meth:`runlog.logfile.LogWriter.metadata` takes it."""


def recording_in(metadata: Metadata) -> RecordingRecord:
    """The log's :data:`RECORDING` record (empty if it has none)."""
    return cast(RecordingRecord, dict(metadata.get(RECORDING, {})))


def time_base_ns(metadata: Metadata) -> int:
    """The log time that a lockstep run's sim time is added to (its :data:`RECORDING`
    record's ``log_time_base_ns``); 0 where the log does not say."""
    return int(recording_in(metadata).get("log_time_base_ns", "0") or 0)


def recording_end_in(metadata: Metadata) -> RecordingEndRecord | None:
    """The log's :data:`RECORDING_END` record; None if its recorder did not finish it."""
    end = metadata.get(RECORDING_END)
    return None if end is None else cast(RecordingEndRecord, dict(end))


def controller_in(metadata: Metadata) -> ControllerRecord:
    """The log's :data:`CONTROLLER` record (empty if it has none)."""
    return cast(ControllerRecord, dict(metadata.get(CONTROLLER, {})))
