"""Dynamics: rigid body, ZOH, stepper (Python and C), runner, state, commands, config."""
