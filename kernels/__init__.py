"""OpenCL C 1.2 kernel sources, shipped inside the wheel as package data of gi.kernels."""
