"""Capability maps' applications: the ura capmap command and its Meshcat views."""
