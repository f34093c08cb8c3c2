"""swarm: potential-function formation control with trajectory tracking, over Zenoh.

The core every role shares: configuration, messages, keys, the mathematics of the potential
and the kinematics, the single-process simulator and the CLI.
"""

from .config import Config, ConfigError, load_config
from .messages import MessageError

__all__ = ["Config", "ConfigError", "MessageError", "load_config"]
__version__ = "0.1.0"
