"""hybridnav: simulate, compare and verify hybrid control architectures for wheeled mobile robots."""

__version__ = "0.1.0"
