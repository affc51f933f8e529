"""Example controllers of docs/controllers.md: run them with ``PYTHONPATH=.`` from the tree."""
