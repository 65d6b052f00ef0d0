"""hydroelastic_ros: structural state of a slender axisymmetric underwater body in real time."""

__version__ = '0.1.0'
