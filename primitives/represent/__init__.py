"""Representing motion: kinematic substructures, per-frame rotation features, segment descriptors, PCA."""
