"""Rules: LPM-simulated baselines, thresholds, decisions and fault identification."""
