"""Preloaded by the local pool's forkserver: the world's modules and what a run imports
on its way (scipy's sparse graphs, special functions and optimizers are imported where
first used, so ``twin run`` starts fast), imported once, so each forked worker starts
warm. A broken import is left for the runs to report as failures."""

try:  # noqa: SIM105
    import scipy.optimize  # noqa: F401
    import scipy.sparse.csgraph  # noqa: F401
    import scipy.special  # noqa: F401

    import twin.estimation  # noqa: F401
    import twin.world  # noqa: F401
except Exception:  # noqa: BLE001
    pass
