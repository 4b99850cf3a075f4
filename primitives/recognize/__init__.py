"""Recognizing actions with a vocabulary: whole segments, or frames one at a time."""
