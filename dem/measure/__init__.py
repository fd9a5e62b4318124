"""Measurements on DEM states: coarse-grained fields (the velocity fields of Fig. 1), the
structure of a packing."""

from .structure import packing_report
from .velocity_field import coarse_grained_fields, velocity_from

__all__ = ["coarse_grained_fields", "packing_report", "velocity_from"]
