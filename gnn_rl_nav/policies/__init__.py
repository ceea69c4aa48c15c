"""Shipped trained policies with their model cards."""
