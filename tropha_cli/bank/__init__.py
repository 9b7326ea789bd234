"""The image bank: feature extraction, scoring of a query against every state, the bank file."""
