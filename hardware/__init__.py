"""Real devices behind the twin's device interfaces (``twin.devices``), and how they are
wired (rig files). ``hardware.runtime`` runs a scenario's controllers on them in wall-clock
time; ``twin hil`` runs the same drivers against the twin's wire-level emulators."""
