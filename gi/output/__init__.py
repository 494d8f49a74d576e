"""After the bake: the bake folder (its one reader and writer), the outputs written into it, and
what reads it back (sample, inspect, sweep)."""
