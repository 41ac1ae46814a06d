"""Capability maps (thesis Sec. 3.4).

Voxelised workspace, batched analytic IK, reachability / manipulability / collision indices
and the relational store.
"""
