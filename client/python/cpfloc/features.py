"""Query features as cpfloc-server wants them: OpenCV SIFT, RootSIFT quantised like COLMAP
(round(512 * sqrt(v / |v|_1)) capped at 255) and keypoints with (0, 0) at the top-left corner of
the top-left pixel (OpenCV's keypoints + 0.5). The same as the C++ client's extractor
(src/features/sift_extractor.cc), with the same defaults."""
import numpy as np


def sift_to_root_sift(sift):
    """float SIFT descriptors (N x 128) -> uint8 RootSIFT (N x 128); all-zero rows stay zero."""
    sift = np.abs(np.asarray(sift, dtype=np.float64))
    l1 = sift.sum(axis=1, keepdims=True)
    root = np.sqrt(np.divide(sift, l1, out=np.zeros_like(sift), where=l1 > 0))
    return np.minimum(255.0, np.floor(512.0 * root + 0.5)).astype(np.uint8)


def extract(image, max_features=8000, contrast_threshold=0.02, edge_threshold=10.0, max_image_size=0):
    """SIFT -> RootSIFT of an image (a path, or a grayscale / BGR numpy array).

    Returns (keypoints float32 N x 2 in the original image's pixels, descriptors uint8 N x 128,
    (width, height)). Raises FileNotFoundError / ValueError for a missing or undecodable image."""
    import cv2  # python3-opencv; only needed here

    if isinstance(image, (str, bytes)) or hasattr(image, "__fspath__"):
        path = image
        image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if image is None:
            import os
            if not os.path.isfile(str(path)):
                raise FileNotFoundError("image '%s' does not exist or is not a file" % path)
            raise ValueError("image '%s' cannot be decoded" % path)
    elif image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    height, width = image.shape[:2]
    scale = 1.0
    if max_image_size > 0 and max(width, height) > max_image_size:
        scale = max_image_size / max(width, height)
        image = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    sift = cv2.SIFT_create(int(max_features), 3, contrast_threshold, edge_threshold, 1.6)
    keypoints, descriptors = sift.detectAndCompute(image, None)
    if descriptors is None:
        return np.zeros((0, 2), np.float32), np.zeros((0, 128), np.uint8), (width, height)
    xy = np.array([kp.pt for kp in keypoints], dtype=np.float64)
    # OpenCV puts (0, 0) at the centre of the top-left pixel; cpfloc (COLMAP) at its corner.
    xy = (xy + 0.5) / scale
    xy[:, 0] = np.clip(xy[:, 0], 0, width)
    xy[:, 1] = np.clip(xy[:, 1], 0, height)
    return xy.astype(np.float32), sift_to_root_sift(descriptors), (width, height)
