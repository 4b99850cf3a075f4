"""The trained vocabulary: its typed parts in memory and its versioned file."""
