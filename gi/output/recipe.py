"""`scene.toml` in a bake folder: the scene file that makes the same bake again.

It is the scene's recipe (`Scene.recipe`: the scene file as it resolved, every reference an
absolute path, gi.scene.file) with a [bake] table of every setting the bake used, command-line
flags included. `gi-bake bake DIR/scene.toml` gives the same bake (same key, same pixels; the
absolute paths need `--allow-outside-files` where they leave DIR).
"""

from __future__ import annotations

from dataclasses import fields

import tomli_w

from gi.bake.settings import BakeSettings
from gi.scene.file import BAKE_KEYS

# the [bake] keys a recipe writes: the settings the scene file's [bake] can hold (the rest,
# tolerance and max_bounces, have no flag and no key)
SETTING_KEYS = tuple(f.name for f in fields(BakeSettings) if f.name in BAKE_KEYS)


def recipe_toml(recipe: dict, settings: BakeSettings, adaptive: dict | None = None) -> str:
    """The TOML text: the recipe, then [bake] (None values, which TOML cannot hold, left out:
    they are the defaults, as is directional's none); `adaptive` adds target_error /
    time_budget when given."""
    bake = {k: getattr(settings, k) for k in SETTING_KEYS if getattr(settings, k) is not None}
    if bake.get("directional") == "none":  # left out: a flat bake's recipe as it was
        del bake["directional"]
    bake.update({k: v for k, v in (adaptive or {}).items() if v is not None})
    head = "# the scene file of this bake: `gi-bake bake scene.toml` makes it again\n"
    return head + tomli_w.dumps({**recipe, "bake": bake})
