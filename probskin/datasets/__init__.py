"""Public recordings the examples use, fetched and checked against pinned SHA-256 hashes."""
