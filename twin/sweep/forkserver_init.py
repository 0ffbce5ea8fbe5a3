"""Imported by the local pool's forkserver only (its preload list, ``backends._mp_context``):
the forkserver exits when the sweep that started it does, even after ``kill -9``.

Every worker holds the forkserver's "alive" pipe open (so it could start processes of
its own), so a forkserver never notices by itself that its owner is gone, and the
workers wait for work forever. Tied to its parent here, it is killed with it, and each
worker, tied to the forkserver at start-up (``twin.lifeline.pool_worker_init``), follows.
"""

from twin.lifeline import die_with_parent

die_with_parent()
