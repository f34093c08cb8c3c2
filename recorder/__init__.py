"""The recorder role (``python -m recorder``): the run's whole key space into one
self-describing MCAP file; and the live-view role (``python -m recorder.live``): the same
derived channels served to Foxglove Studio while the run goes.

Modules: :mod:`~recorder.recorder` (the recorder process), :mod:`~recorder.live` (the live
view). What they write and serve, and the tools that read a log back, are the library
:mod:`runlog`.
"""
