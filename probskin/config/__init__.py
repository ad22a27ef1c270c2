"""Configuration a user writes: the model file (TOML, with its virtual landmarks) and the study file."""
