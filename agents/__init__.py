"""agents role."""
