"""The one seam between a role and Zenoh: sessions, the :class:`~bus.role.Role` a role
process talks through, and the arguments every role process takes."""
