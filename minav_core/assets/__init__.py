"""Weights shipped with the package (the simulator encoder, loaded by path like a hub checkpoint)."""
