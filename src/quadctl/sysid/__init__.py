"""Real flights against the plant: replay with prediction errors, identification."""
