"""The DNFI client (thesis section 5.3, chapter 6): G-buffer, shadow maps, tiled light culling, differential shading."""
