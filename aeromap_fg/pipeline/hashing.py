"""Re-export of :mod:`aeromap_fg.io.hashing` (its home since the I/O layer was unified)."""

from aeromap_fg.io.hashing import canonical_json, sha256_file, sha256_json, sha256_path, sha256_tree

__all__ = ["canonical_json", "sha256_file", "sha256_json", "sha256_path", "sha256_tree"]
