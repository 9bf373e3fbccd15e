"""Lumped-parameter models of planetary sets and the back-to-back bench."""
