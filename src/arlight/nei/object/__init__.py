"""The virtual object (thesis sections 7.4.2 and 7.4.3): its placement, solid voxelisation and shading."""
