"""The trainer: motions and ranges in, a vocabulary out."""
