"""Geometry and initial conditions: the base, solid obstacles and the initial surface."""

from chuteflow.geometry.obstacles import obstacle_mask, pyramid_mask, wedge_mask
from chuteflow.geometry.initial import initial_depth, fourier_surface, tilted_base

__all__ = ["obstacle_mask", "wedge_mask", "pyramid_mask", "initial_depth", "fourier_surface", "tilted_base"]
