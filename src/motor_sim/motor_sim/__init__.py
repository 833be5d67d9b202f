"""Simulated geared DC motor: bond graph models, exact integration and the plant node."""
