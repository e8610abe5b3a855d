"""Python client of cpfloc-server (docs/CLIENT.md "Python").

    import cpfloc
    with cpfloc.Client("127.0.0.1:50051", model="castle", token=None) as client:
        keypoints, descriptors, size = cpfloc.extract("query.jpg")
        pose = client.localize(keypoints, descriptors,
                               cpfloc.Intrinsics("SIMPLE_RADIAL", [f, cx, cy, k], *size))
        if pose.success:
            print(pose.camera_center)
"""
from cpfloc.client import Client, Intrinsics, LocalizeError, Pose, Prior, Stream
from cpfloc.features import extract, sift_to_root_sift

__all__ = ["Client", "Intrinsics", "LocalizeError", "Pose", "Prior", "Stream", "extract",
           "sift_to_root_sift"]
__version__ = "0.1.0"
