"""Action units: clustering the body-level embedding (sweep-and-prune, k-means)."""
