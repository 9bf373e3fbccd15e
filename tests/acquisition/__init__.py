"""Tests of the acquisition file formats, registry and adapter contract."""
