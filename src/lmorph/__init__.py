"""lmorph: L-system grown mass-spring networks for morphological computation."""

__version__ = "0.1.0"
