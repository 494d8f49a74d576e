"""SH probes for dynamic meshes (paper §5.2.2-5.2.4): capture, placement, keys, interpolation."""
