"""Acquisition: files, CAN and MCAP to Recordings and streams of blocks, and back."""
