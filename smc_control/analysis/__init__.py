"""Offline study of recorded runs: metrics, response figures, reports, plots."""
