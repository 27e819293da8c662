"""Natural environment illumination (thesis chapter 7): one RGB-D camera with unknown auto
exposure and white balance; colour compensation, environment capture, augmentation."""
