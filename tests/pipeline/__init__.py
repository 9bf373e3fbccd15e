"""Tests of the signal-processing pipeline: spectra, envelope, evidence, indicators, streaming."""
