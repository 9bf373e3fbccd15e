"""Tests of baselines: schema, fitting, commissioning."""
