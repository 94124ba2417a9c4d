"""Accuracy and speed benchmarks (not tests): `make bench` or `python -m benchmarks`."""
