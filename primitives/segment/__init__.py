"""Cutting motion into training points: spans, automatic segmentation, time normalization."""
