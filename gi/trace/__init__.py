"""Visibility: the BVH and its traversal, orthographic frames, shadow maps (paper §6.2)."""
