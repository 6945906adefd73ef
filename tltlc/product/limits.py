"""The bounds of the world searches (numpy-free, so that callers can name them cheaply)."""

DEFAULT_MAX_STATES = 2_000_000  # (positions, ..., FSPA state) pairs a search may visit
