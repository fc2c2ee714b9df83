"""The scene as plain data, and its samplers."""
