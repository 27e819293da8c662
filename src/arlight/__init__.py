"""arlight: physically based coherent augmented reality.

Two frameworks of the dissertation in ``shared/reference/thesis.txt``: distributed near-field
illumination (chapters 5 and 6) and natural environment illumination (chapter 7).
"""

__version__ = "0.1.0"
