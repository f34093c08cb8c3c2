"""recorder role: the run's whole key space into one self-describing MCAP file, and the tools
that read it back (``swarm log info|recover|plot``, ``swarm replay [--verify]``).

Modules: :mod:`~recorder.topics` (what each channel holds), :mod:`~recorder.foxglove`
(Foxglove well-known schemas), :mod:`~recorder.derive` (per-tick derived channels, pure),
:mod:`~recorder.recording` (samples -> file, no Zenoh), :mod:`~recorder.process` (the Zenoh
process), :mod:`~recorder.logfile` (MCAP writing and tolerant reading),
:mod:`~recorder.analysis` (a log back into Config and Trajectory), :mod:`~recorder.verify`,
:mod:`~recorder.replay`, :mod:`~recorder.plot`, :mod:`~recorder.synthetic`.
Heavy modules (matplotlib, Zenoh) are imported only by the commands that need them.
"""

from .logfile import LogError, LogMessage, LogReadout, LogWriter, read_log

__all__ = ["LogError", "LogMessage", "LogReadout", "LogWriter", "read_log"]
