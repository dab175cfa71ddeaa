"""The measurement service."""
