"""Decentralized multi-robot navigation: GCN policy, APF and Lagrangian refinement."""

__version__ = '0.1.0'
