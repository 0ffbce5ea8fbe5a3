"""Pure physical models (no SimPy, no scenario files): one module per model."""
