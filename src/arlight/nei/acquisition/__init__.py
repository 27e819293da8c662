"""Acquisition (thesis sections 7.1 to 7.3): colour compensation, normals, the hash grid of environment samples, splatting."""
