"""Compatibility namespace (re-exports only)."""
