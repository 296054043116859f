"""Figures. Viz reads data (networks, recordings) and never simulates."""

from lmorph.viz.network import plot_network

__all__ = ["plot_network"]
