"""Reading and writing robot descriptions and results."""
