"""Shared fixtures: the project root on sys.path is set by the installed package."""
