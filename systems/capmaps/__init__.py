"""Capability maps (thesis Sec. 3.4): voxelised workspace, batched analytic IK, reachability / manipulability / collision indices, relational store."""
