"""Decentralized multi-robot navigation: GCN policy + APF + Lagrangian refinement (Bi et al. 2025)."""

__version__ = '0.1.0'
