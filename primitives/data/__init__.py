"""Reading motion: file formats, labels CSVs, the motions they name, and the synthetic performer."""
