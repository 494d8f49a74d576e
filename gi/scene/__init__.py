"""Scenes: the model (meshes, materials, lights, environment), its readers (glTF, OBJ, PLY, the TOML
scene file, built-ins) and the baked glTF writer."""
