"""Micro-benchmarks run by `yodo bench ...`."""
