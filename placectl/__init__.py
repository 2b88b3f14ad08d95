"""placectl: teach a UR5 a precision placement from one demonstration."""

__version__ = "0.1.0"
