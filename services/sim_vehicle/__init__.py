"""The sim_vehicle service."""
