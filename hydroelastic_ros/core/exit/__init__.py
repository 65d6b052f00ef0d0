"""Water exit and entry: immersion, the stepper on a family, its internal loads."""
