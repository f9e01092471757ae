"""Exact references for tests and notebooks: Riemann problems, Sedov blast waves, Kepler."""
