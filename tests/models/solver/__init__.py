"""Tests of the gear-agnostic Newmark/Woodbury solver."""
