"""usv-companion: an ODE limit-cycle planner and sliding-mode controller for small USVs."""

__version__ = "0.1.0"
