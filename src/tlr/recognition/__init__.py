"""Recognition: the inter-frame buffer, MSER box correction, colour from hue, temporal state logic."""
