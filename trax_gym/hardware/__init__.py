"""The hardware side: backends that drive the real chair with the simulator's step API."""
