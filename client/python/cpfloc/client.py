"""Client, Stream, Pose, Prior, Intrinsics: the cpfloc.v1.Localization API with numpy arrays.

Every call carries `x-cpfloc-model` metadata (a proxy routes on it, docs/DEPLOY.md) and, with a
token, `authorization: Bearer TOKEN` (docs/SECURITY.md). Conventions (docs/ARCHITECTURE.md):
keypoints in pixels with (0, 0) at the top-left corner of the top-left pixel; poses are
cam_from_world, x_cam = R(q) X + t, q = (w, x, y, z)."""
import dataclasses
import queue
from typing import Optional, Sequence

import grpc
import numpy as np

from cpfloc.v1 import localization_pb2 as pb
from cpfloc.v1 import localization_pb2_grpc as pb_grpc

MODEL_METADATA_KEY = "x-cpfloc-model"


class LocalizeError(Exception):
    """A call the server refused (INVALID_ARGUMENT, NOT_FOUND, UNAUTHENTICATED, ...): `code` is
    the grpc.StatusCode, the message the server's (it names the bad field)."""

    def __init__(self, code, message):
        super().__init__("%s: %s" % (code.name if hasattr(code, "name") else code, message))
        self.code = code
        self.message = message


@dataclasses.dataclass
class Intrinsics:
    """The query camera in COLMAP's terms, and the image size (pixels). params=None sends only
    the size: the server estimates the focal (P4Pf)."""
    model: str
    params: Optional[Sequence[float]]
    width: int
    height: int


@dataclasses.dataclass
class Prior:
    """Where the camera roughly is, in the model's world frame: the centre within radius_m of
    position; optionally its cam_from_world rotation (w, x, y, z) or gravity (the world's down
    direction `gravity_world` as seen in the camera, `gravity_camera`), within max_angle_deg."""
    position: Sequence[float]
    radius_m: float
    cam_from_world_rotation: Optional[Sequence[float]] = None
    gravity_camera: Optional[Sequence[float]] = None
    gravity_world: Optional[Sequence[float]] = None
    max_angle_deg: float = 0.0

    def to_proto(self):
        message = pb.PosePrior(radius_m=float(self.radius_m), max_angle_deg=float(self.max_angle_deg))
        _set_vector(message.position, self.position)
        if self.cam_from_world_rotation is not None:
            w, x, y, z = (float(v) for v in self.cam_from_world_rotation)
            message.cam_from_world_rotation.CopyFrom(pb.Quaternion(w=w, x=x, y=y, z=z))
        if self.gravity_camera is not None:
            _set_vector(message.gravity_camera, self.gravity_camera)
        if self.gravity_world is not None:
            _set_vector(message.gravity_world, self.gravity_world)
        return message


@dataclasses.dataclass
class Pose:
    """One answer. success False: not localized (failure_reason says why); the arrays are then
    the identity. rotation = (w, x, y, z) of cam_from_world; translation its t; camera_center
    -R^T t (world frame)."""
    success: bool
    failure_reason: str
    rotation: np.ndarray
    translation: np.ndarray
    camera_center: np.ndarray
    focal_length: float
    num_inliers: int
    inlier_keypoint_indices: np.ndarray
    inlier_point_ids: np.ndarray
    diagnostics: dict
    request_id: str
    model: str
    model_version: str

    @property
    def rotation_matrix(self):
        w, x, y, z = self.rotation
        return np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])

    @classmethod
    def from_proto(cls, response):
        q, t, c = response.cam_from_world_rotation, response.cam_from_world_translation, response.camera_center
        diagnostics = {field.name: value for field, value in response.diagnostics.ListFields()}
        return cls(success=response.success, failure_reason=response.failure_reason,
                   rotation=np.array([q.w, q.x, q.y, q.z]), translation=np.array([t.x, t.y, t.z]),
                   camera_center=np.array([c.x, c.y, c.z]), focal_length=response.focal_length,
                   num_inliers=response.num_inliers,
                   inlier_keypoint_indices=np.array(response.inlier_keypoint_indices, dtype=np.uint32),
                   inlier_point_ids=np.array(response.inlier_point_ids, dtype=np.uint32),
                   diagnostics=diagnostics, request_id=response.request_id, model=response.model,
                   model_version=response.model_version)


def _set_vector(message, values):
    x, y, z = (float(v) for v in values)
    message.x, message.y, message.z = x, y, z


def make_request(model, keypoints, descriptors, intrinsics, prior=None, request_id="",
                 return_inliers=False, timestamp_s=0.0, reset_stream_prior=False):
    """A LocalizeRequest. keypoints: N x 2 (float32 on the wire); descriptors: N x 128 uint8
    RootSIFT. Shape errors raise ValueError before anything is sent."""
    keypoints = np.ascontiguousarray(keypoints, dtype="<f4")
    descriptors = np.ascontiguousarray(descriptors, dtype=np.uint8)
    if keypoints.ndim != 2 or keypoints.shape[1] != 2:
        raise ValueError("keypoints must be N x 2, got shape %s" % (keypoints.shape,))
    if descriptors.ndim != 2 or descriptors.shape[1] != 128 or descriptors.shape[0] != keypoints.shape[0]:
        raise ValueError("descriptors must be %d x 128 uint8, got shape %s" % (keypoints.shape[0], descriptors.shape))
    if intrinsics is None:
        raise ValueError("intrinsics is required (at least the image width and height)")
    request = pb.LocalizeRequest(model=model, image_width=int(intrinsics.width),
                                 image_height=int(intrinsics.height), keypoints_f32=keypoints.tobytes(),
                                 descriptors=descriptors.tobytes(), request_id=request_id,
                                 return_inliers=return_inliers, timestamp_s=float(timestamp_s),
                                 reset_stream_prior=reset_stream_prior)
    if intrinsics.params is not None:
        request.intrinsics.model = intrinsics.model
        request.intrinsics.params.extend(float(p) for p in intrinsics.params)
    if prior is not None:
        request.prior.CopyFrom(prior.to_proto() if isinstance(prior, Prior) else prior)
    return request


def _raise(error):
    raise LocalizeError(error.code(), error.details()) from None


class Stream:
    """One LocalizeStream: frames answered in order. The server keeps the last localized pose
    as the next frame's prior (its radius grows with the time since, on the frames'
    timestamp_s or arrival time); a frame's own prior overrides it, reset=True forgets it.
    Not thread-safe. Use as a context manager or call close()."""

    _END = object()

    def __init__(self, stub, model, metadata, timeout):
        self._model = model
        self._requests = queue.Queue()
        self._responses = stub.LocalizeStream(iter(self._requests.get, self._END), metadata=metadata,
                                              timeout=timeout)
        self._closed = False

    def localize(self, keypoints, descriptors, intrinsics, prior=None, timestamp_s=0.0, reset=False,
                 request_id="", return_inliers=False):
        if self._closed:
            raise LocalizeError(grpc.StatusCode.CANCELLED, "the stream is closed")
        self._requests.put(make_request(self._model, keypoints, descriptors, intrinsics, prior, request_id,
                                        return_inliers, timestamp_s, reset))
        try:
            return Pose.from_proto(next(self._responses))
        except grpc.RpcError as error:
            self._closed = True
            _raise(error)
        except StopIteration:
            self._closed = True
            raise LocalizeError(grpc.StatusCode.UNKNOWN, "the server ended the stream") from None

    def close(self):
        if self._closed:
            return
        self._closed = True
        self._requests.put(self._END)
        try:
            for _ in self._responses:
                pass
        except grpc.RpcError as error:
            if error.code() != grpc.StatusCode.OK:
                _raise(error)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class Client:
    """A connection to cpfloc-server (or a proxy in front of replicas).

    address: "host:port" or "unix:/path". tls: True for the system roots, or a bytes/str path of
    PEM root certificates. token: the bearer token (a server with auth.tokens_file). model: the
    default model name for calls. timeout: seconds per call (a stream: the whole stream)."""

    def __init__(self, address, model=None, tls=False, token=None, timeout=30.0, options=None):
        self.model = model
        self.timeout = timeout
        self._token = token
        channel_options = list(options or []) + [("grpc.max_receive_message_length", 64 << 20),
                                                 ("grpc.max_send_message_length", 64 << 20)]
        if tls:
            roots = None
            if isinstance(tls, (str, bytes)) and not isinstance(tls, bool):
                with open(tls, "rb") as f:
                    roots = f.read()
            credentials = grpc.ssl_channel_credentials(root_certificates=roots)
            self._channel = grpc.secure_channel(address, credentials, options=channel_options)
        else:
            self._channel = grpc.insecure_channel(address, options=channel_options)
        self._stub = pb_grpc.LocalizationStub(self._channel)

    def _model(self, model):
        model = model or self.model
        if not model:
            raise ValueError("no model: pass model= to Client() or to the call")
        return model

    def metadata(self, model):
        """The call metadata: the routing key, and the bearer token when there is one."""
        metadata = [(MODEL_METADATA_KEY, model)]
        if self._token:
            metadata.append(("authorization", "Bearer " + self._token))
        return metadata

    def localize(self, keypoints, descriptors, intrinsics, prior=None, model=None, request_id="",
                 return_inliers=False):
        """One query -> Pose. Not localizing is Pose.success False, not an exception; a refused
        request raises LocalizeError."""
        model = self._model(model)
        request = make_request(model, keypoints, descriptors, intrinsics, prior, request_id, return_inliers)
        try:
            return Pose.from_proto(self._stub.Localize(request, metadata=self.metadata(model), timeout=self.timeout))
        except grpc.RpcError as error:
            _raise(error)

    def stream(self, model=None, timeout=None):
        """A LocalizeStream for frames of one model (see Stream)."""
        model = self._model(model)
        return Stream(self._stub, model, self.metadata(model), timeout or self.timeout)

    def list_models(self):
        """The hosted models: a list of dicts (name, version, state, num_images, ...)."""
        try:
            response = self._stub.ListModels(pb.ListModelsRequest(), metadata=self.metadata(self.model or ""),
                                             timeout=self.timeout)
        except grpc.RpcError as error:
            _raise(error)
        return [{field.name: value for field, value in status.ListFields()} for status in response.models]

    def close(self):
        self._channel.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
