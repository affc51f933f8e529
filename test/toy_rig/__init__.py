"""A toy third rig, added through the registry alone (issue 21, point 1): a one-input
pendulum-on-a-spring with an encoder, its plant node, a PD law and its law node. The
suite registers it with an entry point (``test_registry.py``); nothing outside this
folder names it."""
