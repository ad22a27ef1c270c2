"""Storage of results: atomic writes, the output folder's manifest and gate, the tables (CSV, MOT,
JSON) and the schemas files are checked against when read back, and safe names."""
