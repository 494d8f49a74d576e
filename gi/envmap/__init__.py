"""Environment maps: layouts and exact solid angles, loading, a scene environment as the kernels
read it, preview tone mapping."""
