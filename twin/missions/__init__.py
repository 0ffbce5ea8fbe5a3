"""Mission controllers: SimPy processes that talk only to device interfaces."""
