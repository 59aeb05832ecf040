"""Benchmarks: the engine's overhead over bare back-end calls (``hqp overhead``)."""
