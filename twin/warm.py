"""What a run imports on its way, imported up front: scipy's sparse graphs, special
functions and optimizers, the estimators and the bearing fit are imported where first
used (so ``twin run`` starts fast). The local pool's forkserver preloads this module, so
each forked worker starts warm; a hardware run (and ``twin hil`` before its emulators
start) imports it before any device streams: an import takes a second or more on a busy
machine, and taken mid-mission it is 50 s of mission time at a HIL time factor of 0.02;
taken while devices stream, their messages queue up unread behind it. A broken import is left for the run to report."""

try:  # noqa: SIM105
    import scipy.optimize  # noqa: F401
    import scipy.sparse.csgraph  # noqa: F401
    import scipy.special  # noqa: F401

    import twin.bearing  # noqa: F401
    import twin.estimation  # noqa: F401
    import twin.missions.multistep  # noqa: F401
    import twin.multirobot.multistep  # noqa: F401
    import twin.multirobot.offline  # noqa: F401
    import twin.multirobot.sync  # noqa: F401
    import twin.world  # noqa: F401
except Exception:  # noqa: BLE001
    pass
