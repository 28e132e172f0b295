"""Solid geometry of assemblies: the geometry-kernel contract and the built-in manifold kernel."""

from prompt2craft.geometry.kernel import GeometryKernel, get_kernel

__all__ = ["GeometryKernel", "get_kernel"]
