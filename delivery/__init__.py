"""Delivery: finished frames into movies, image sequences and checked deliverables (issue 15)."""
