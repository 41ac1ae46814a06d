"""Deformable linear objects (thesis Sec. 3.1): mass-spring-damper cables as Drake LeafSystems."""
