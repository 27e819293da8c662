"""The DNFI server (thesis sections 5.1 and 5.2): calibration, radiance atlas, split, VALs and SH."""
