"""flexflight: geometrically-nonlinear flexible structures for flight simulation."""

__version__ = "0.1.0"
