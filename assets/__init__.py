"""Package data: the MJCF of the FLLWR (see README.md in this folder)."""
