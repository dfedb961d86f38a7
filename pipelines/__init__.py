"""semmap pipelines: the stages, their I/O and the math they share (a Python API as well as the CLI's)."""

__version__ = "0.1.0"
