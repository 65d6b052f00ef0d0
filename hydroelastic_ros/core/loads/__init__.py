"""Loads: the vehicle loads and their coefficients, and the internal loads."""
