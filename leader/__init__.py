"""leader role."""
