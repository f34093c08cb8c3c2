"""recorder role."""
