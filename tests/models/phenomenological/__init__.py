"""The phenomenological planetary vibration model (independent validation simulator)."""
