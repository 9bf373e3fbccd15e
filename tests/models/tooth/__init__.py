"""Tests of tooth contact physics: involute geometry, energy stiffness, cracks, spalls."""
