"""Placeholder; filled by its plugin implementation."""
