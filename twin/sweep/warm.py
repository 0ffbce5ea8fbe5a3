"""Preloaded by the local pool's forkserver: the world's modules, imported once, so each
forked worker starts warm. A broken import is left for the runs to report as failures."""

try:  # noqa: SIM105
    import twin.world  # noqa: F401
except Exception:  # noqa: BLE001
    pass
