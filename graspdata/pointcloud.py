"""Moved to :mod:`graspdata.converters.pointcloud`; this name stays for the modules that still
import it (``cli/cornell.py``, ``train/data.py``, ``synth.py``)."""

from .converters.pointcloud import (
    HOLES,
    PointCloud,
    cloud_to_depth,
    depth_from_cloud,
    depth_name,
    encode_pcd,
    encode_tiff_float,
    find_clouds,
    inpaint_holes,
    read_pcd,
)

__all__ = [
    "HOLES",
    "PointCloud",
    "cloud_to_depth",
    "depth_from_cloud",
    "depth_name",
    "encode_pcd",
    "encode_tiff_float",
    "find_clouds",
    "inpaint_holes",
    "read_pcd",
]
