"""Benchmark scripts (they print figures; none of them is a test)."""
