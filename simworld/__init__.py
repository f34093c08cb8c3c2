"""simworld role."""
