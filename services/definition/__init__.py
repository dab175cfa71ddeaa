"""The definition service."""
