"""The captured environment as NEI rendering queries it (thesis section 7.4.1): environment map, distance impostor, voxel cone tracing."""
