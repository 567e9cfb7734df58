"""Sequence records, the synthetic generator, the FullBodyManipulation loader, windows and features."""
