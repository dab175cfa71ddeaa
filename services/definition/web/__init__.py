"""The definition service's web edge: REST API, web HMI and pilot app (static files)."""

__all__: list[str] = []
