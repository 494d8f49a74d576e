"""The lightmap atlas (paper §6.1): lightmap UVs, the position/normal/albedo/emission atlases,
gutters, seams."""
