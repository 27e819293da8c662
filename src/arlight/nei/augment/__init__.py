"""Augmenting frames (thesis sections 7.5 and 7.6): material estimation, differential background, composition, outputs."""
