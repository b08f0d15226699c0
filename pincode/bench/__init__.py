"""Benchmarks a user can run on their own hardware: inference, pipeline, training (DESIGN §8)."""
