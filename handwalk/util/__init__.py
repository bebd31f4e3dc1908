"""Small utilities shared across layers."""
