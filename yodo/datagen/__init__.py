"""Synthetic NUNOCS training data: objects dropped in SAPIEN, seen by the project's camera."""
