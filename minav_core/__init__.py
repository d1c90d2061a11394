"""MINav core library: simulator, encoders, goal filtering, relabeling, TD3+BC, FQE, deployment."""

__version__ = "0.1.0"
