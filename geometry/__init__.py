"""Point clouds: segmentation, the touching and support graph, and free and forbidden approach directions."""
