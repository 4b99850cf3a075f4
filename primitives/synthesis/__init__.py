"""Generalizing units: parameterized action primitives (interpolation) and behavior primitives."""
