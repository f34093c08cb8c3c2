"""The top layer: the ``swarm`` command line and the ``swarm up`` launcher."""
