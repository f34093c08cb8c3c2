"""A run's log: the MCAP file the recorder writes, what its channels hold, and the tools that
read it back (``swarm log info|recover|plot``, ``swarm replay [--verify]``).

A library, not a role: the recorder and live-view roles (:mod:`recorder`) and the launcher
use it. Modules: :mod:`~runlog.topics` (what each channel holds), :mod:`~runlog.foxglove`
(Foxglove well-known schemas), :mod:`~runlog.derive` (per-tick derived channels, pure),
:mod:`~runlog.recording` (samples -> file, no Zenoh), :mod:`~runlog.logfile` (MCAP writing
and tolerant reading), :mod:`~runlog.readback` (a log back into Config and Trajectory),
:mod:`~runlog.metadata` (the log's metadata records: names and keys, once),
:mod:`~runlog.verify`, :mod:`~runlog.replay`, :mod:`~runlog.plot`, :mod:`~runlog.layout`
(the Foxglove layout), :mod:`~runlog.cli` (the ``swarm log`` and ``swarm replay`` commands).
Heavy modules (matplotlib, Zenoh) are imported only by the commands that need them.
"""

from .logfile import LogError, LogMessage, LogReadout, LogWriter, read_log

__all__ = ["LogError", "LogMessage", "LogReadout", "LogWriter", "read_log"]
