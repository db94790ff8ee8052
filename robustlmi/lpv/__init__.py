"""Generic gridded LPV induced-L2 synthesis: LMIs (13)-(15), controller (16)-(18), check (20)."""

from .plant import GeneralizedPlant, GriddedPlant, UncertainPlant

__all__ = ["GeneralizedPlant", "GriddedPlant", "UncertainPlant"]
