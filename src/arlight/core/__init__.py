"""Shared foundations: backend, cameras, colour, SH, sampling, BRDFs, cube maps, meshes, I/O."""
