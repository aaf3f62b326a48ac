"""Package data of pincal: robot descriptions and per-robot defaults (see README.md here)."""
