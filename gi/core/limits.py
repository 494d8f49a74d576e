"""The magnitudes gi accepts, in one place: beyond them float32 sums overflow or positions lose
their metres. gi.scene.validate holds scenes to them; the environment map reader too."""

MAX_RADIANCE = 1e12  # W/(m^2 sr): 1e5 x the sun's disc; float32 sums of E stay far from 3e38
MAX_INTENSITY = 1e12  # lux (directional) or candela (point, spot)
MAX_COORDINATE = 1e7  # metres from the origin (float32 keeps ~1 m there; beyond, nothing works)
MAX_TRIANGLES = 20_000_000  # a scene's triangles (the BVH and the atlas's triangle arrays)
MAX_INSTANCES = 20_000  # glTF mesh nodes: each becomes a mesh with its own Python-side work
