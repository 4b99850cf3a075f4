"""Scoring vocabularies: the evaluation contract, agreement metrics and figures."""
