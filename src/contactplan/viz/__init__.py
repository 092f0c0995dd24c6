"""Figures and animations of plans (matplotlib, imported lazily by each function)."""
