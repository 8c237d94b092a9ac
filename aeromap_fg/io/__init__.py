"""File formats shared between stages (see docs/formats.md)."""
