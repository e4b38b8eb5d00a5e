"""iab — analysis, synthesis and safe control of in-parallel soft pneumatic head manipulators."""

__version__ = "0.1.0"
