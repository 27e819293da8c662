"""Light sources beyond the point cloud's radiance: bright lights sampled apart, clipped lights' brightness recovered, the real surfaces' gloss."""
