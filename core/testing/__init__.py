"""Reusable checks for plugin authors: the contract suite and small fixtures."""
