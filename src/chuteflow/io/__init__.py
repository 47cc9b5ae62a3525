"""Input/output: datasets, writers, checkpoints, run summaries."""
