"""The drone_interface service."""
