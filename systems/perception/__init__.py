"""Perception for collision avoidance (thesis Sec. 4.5): camera clouds to environment clouds.

Pure math (numpy / scipy):
  filters      voxel downsampling, crop box around the robot, statistical and radius outlier
               removal, the RDF iso-surface self filter; ``filter_cloud`` runs the pipeline
  reflections  seeded spurious clusters near the robot surface (specular artefacts)
  lcm_cloud    Drake's ``lcmt_point_cloud`` codec and a replay publisher (hardware port)
Drake systems (import explicitly): ``systems`` — CloudPipeline, ReflectionInjector,
LcmPointCloudReceiver.
"""

from .filters import (
    CloudFilterParams,
    CloudFilterReport,
    crop_box,
    filter_cloud,
    radius_outlier_removal,
    robot_box,
    statistical_outlier_removal,
    voxel_downsample,
)
from .reflections import ReflectionModel, ReflectionParams

__all__ = [
    "CloudFilterParams",
    "CloudFilterReport",
    "ReflectionModel",
    "ReflectionParams",
    "crop_box",
    "filter_cloud",
    "radius_outlier_removal",
    "robot_box",
    "statistical_outlier_removal",
    "voxel_downsample",
]
