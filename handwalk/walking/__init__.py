"""handwalk."""
