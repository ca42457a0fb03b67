"""Simulation: physics scene, cameras, sensor models."""
