"""Distributed near-field illumination (thesis chapters 5 and 6): the server's light model
(virtual area lights and SH), its wire codec, and the client's rendering."""
