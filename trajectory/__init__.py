"""Trajectory generation from an image of a closed shape (paper Section 3)."""
