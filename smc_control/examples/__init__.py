"""Examples of nodes that work with the package's plants without importing the package."""
