"""Load: the mission file model, the YAML loader that reports FILE:LINE:COL problems, and its JSON Schema."""
