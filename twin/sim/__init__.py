"""Simulated devices: the ``twin.devices`` interfaces over the world's truth and physics."""
