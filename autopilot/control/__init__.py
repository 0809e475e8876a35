"""Flight-control cores: reference generation and the thesis' three LPV control schemes (pure)."""
