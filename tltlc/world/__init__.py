"""Worlds: the graph, heterogeneous agents and their service requests (paper, Section 3)."""
