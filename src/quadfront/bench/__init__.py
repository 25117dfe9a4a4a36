"""Benchmarks: suites and the side-by-side runner against peers (Gmsh)."""
