"""Python client of clearanced (the clearance mapping service).

Runs with Debian's /usr/bin/python3 and python3-grpcio. The gRPC stubs are generated at build
time into BUILD_DIR/python (cmake target clearance_python_stubs); this package finds them on
sys.path, in $CLEARANCE_PYTHON_STUBS, or in ../../build/python beside this checkout.

Arrays: inputs may be numpy arrays or plain sequences (lists of [x, y, z], flat lists, ...);
results are numpy arrays when numpy is installed and plain lists otherwise.
"""

import array
import os
import sys

try:
    import numpy as _np
except ImportError:  # numpy is optional
    _np = None


def _import_stubs():
    try:
        from clearance.v1 import map_service_pb2, map_service_pb2_grpc
        return map_service_pb2, map_service_pb2_grpc
    except ImportError:
        pass
    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [os.environ.get("CLEARANCE_PYTHON_STUBS", ""),
                  os.path.join(here, "..", "..", "..", "build", "python")]
    for path in candidates:
        if path and os.path.isfile(os.path.join(path, "clearance", "v1", "map_service_pb2.py")):
            sys.path.insert(0, os.path.abspath(path))
            from clearance.v1 import map_service_pb2, map_service_pb2_grpc
            return map_service_pb2, map_service_pb2_grpc
    raise ImportError("clearance gRPC stubs not found: build the clearance_python_stubs target "
                      "(scripts/test.sh does) or set CLEARANCE_PYTHON_STUBS to BUILD_DIR/python")


pb, pb_grpc = _import_stubs()
import grpc  # noqa: E402  (python3-grpcio)

__all__ = ["Client", "ClearanceError", "pb"]


class ClearanceError(RuntimeError):
    """A call failed: .code is the grpc.StatusCode, str() the daemon's message."""

    def __init__(self, method, error):
        self.code = error.code()
        self.details = error.details()
        super().__init__("%s failed: %s: %s" % (method, self.code.name, self.details))


def _floats(values, width, name):
    """Packs values (numpy array, flat or nested sequence) as little-endian float32 bytes."""
    if _np is not None and isinstance(values, _np.ndarray):
        flat = _np.ascontiguousarray(values, dtype="<f4").reshape(-1)
        data = flat.tobytes()
        count = flat.size
    else:
        flat = array.array("f")
        for v in values:
            if isinstance(v, (list, tuple)) or (_np is not None and isinstance(v, _np.ndarray)):
                flat.extend(float(x) for x in v)
            else:
                flat.append(float(v))
        if sys.byteorder != "little":
            flat.byteswap()
        data = flat.tobytes()
        count = len(flat)
    if width and count % width != 0:
        raise ValueError("%s: %d values is not a multiple of %d" % (name, count, width))
    return data


def _unpack(data, typecode="f"):
    a = array.array(typecode)
    a.frombytes(data)
    if sys.byteorder != "little" and typecode != "B":
        a.byteswap()
    if _np is not None:
        return _np.frombuffer(data, dtype={"f": "<f4", "I": "<u4", "B": "u1"}[typecode]).copy()
    return a.tolist()


def _pose(pose):
    """pose: (translation [x, y, z], quaternion [w, x, y, z]) or a 4x4 matrix (nested or numpy)."""
    p = pb.Pose()
    if len(pose) == 4:  # a 4x4 matrix
        m = [[float(pose[r][c]) for c in range(4)] for r in range(4)]
        t = (m[0][3], m[1][3], m[2][3])
        w = (1.0 + m[0][0] + m[1][1] + m[2][2]) ** 0.5 / 2.0
        if w < 1e-6:
            raise ValueError("pose matrix: rotations by 180 degrees must be given as a quaternion")
        q = (w, (m[2][1] - m[1][2]) / (4 * w), (m[0][2] - m[2][0]) / (4 * w), (m[1][0] - m[0][1]) / (4 * w))
    else:
        t, q = pose
    p.translation_m.x, p.translation_m.y, p.translation_m.z = (float(v) for v in t)
    p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z = (float(v) for v in q)
    return p


_INTERPOLATION = {"trilinear": pb.INTERPOLATION_TRILINEAR, "nearest": pb.INTERPOLATION_NEAREST}
_UNKNOWN = {"occupied": pb.UNKNOWN_POLICY_OCCUPIED, "free": pb.UNKNOWN_POLICY_FREE}


class Client:
    """A connection to clearanced. Every call has a deadline of timeout_s seconds."""

    def __init__(self, address="127.0.0.1:50051", token=None, tls_ca=None, tls_server_name=None,
                 timeout_s=30.0, max_message_bytes=64 << 20):
        options = [("grpc.max_receive_message_length", max_message_bytes),
                   ("grpc.max_send_message_length", max_message_bytes)]
        if tls_ca is not None:
            with open(tls_ca, "rb") as f:
                credentials = grpc.ssl_channel_credentials(root_certificates=f.read())
            if tls_server_name:
                options.append(("grpc.ssl_target_name_override", tls_server_name))
            self._channel = grpc.secure_channel(address, credentials, options=options)
        else:
            self._channel = grpc.insecure_channel(address, options=options)
        self._stub = pb_grpc.MapServiceStub(self._channel)
        self._metadata = [("authorization", "Bearer " + token)] if token else None
        self.timeout_s = timeout_s

    def close(self):
        self._channel.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _call(self, name, request):
        try:
            return getattr(self._stub, name)(request, timeout=self.timeout_s, metadata=self._metadata,
                                             wait_for_ready=True)
        except grpc.RpcError as e:
            raise ClearanceError(name, e) from None

    def _stream(self, name, request):
        try:
            return list(getattr(self._stub, name)(request, timeout=self.timeout_s, metadata=self._metadata,
                                                  wait_for_ready=True))
        except grpc.RpcError as e:
            raise ClearanceError(name, e) from None

    # ---- scans ----------------------------------------------------------------------------

    def integrate_depth(self, depth_m, width, height, fx, fy, cx, cy, pose, wait=True, sensor_id="python",
                        stamp_ns=0):
        """Fuses a depth image (metres, row-major width x height floats) seen from pose."""
        r = pb.IntegrateDepthRequest(sensor_id=sensor_id, stamp_ns=stamp_ns, wait_until_integrated=wait)
        r.sensor_pose.CopyFrom(_pose(pose))
        r.depth.width_px, r.depth.height_px = width, height
        r.depth.encoding = pb.DEPTH_ENCODING_FLOAT32
        r.depth.depth_scale_m = 1.0
        r.depth.data = _floats(depth_m, 0, "depth_m")
        r.depth.intrinsics.fx_px, r.depth.intrinsics.fy_px = fx, fy
        r.depth.intrinsics.cx_px, r.depth.intrinsics.cy_px = cx, cy
        return self._call("IntegrateDepth", r)

    def integrate_points(self, points, pose, confidence=None, wait=True, sensor_id="python", stamp_ns=0):
        """Fuses points (sensor frame, metres) measured from pose."""
        r = pb.IntegratePointCloudRequest(sensor_id=sensor_id, stamp_ns=stamp_ns, wait_until_integrated=wait)
        r.sensor_pose.CopyFrom(_pose(pose))
        r.points_xyz_f32 = _floats(points, 3, "points")
        if confidence is not None:
            r.confidence_f32 = _floats(confidence, 0, "confidence")
        return self._call("IntegratePointCloud", r)

    # ---- queries --------------------------------------------------------------------------

    def query(self, points, gradients=True, interpolation="trilinear", unknown="occupied", min_map_version=0):
        """Distances at points -> dict(distances, gradients (n x 3 flat), observed, map_version).

        Where the map is unknown (observed 0) the distance is 0 with unknown="occupied", or the
        distance to the nearest known obstacle capped at the max distance with unknown="free"."""
        r = pb.QueryDistanceRequest(points_xyz_f32=_floats(points, 3, "points"), want_gradients=gradients,
                                    interpolation=_INTERPOLATION[interpolation], min_map_version=min_map_version,
                                    unknown_policy=_UNKNOWN[unknown])
        reply = self._call("QueryDistance", r)
        return {"map_version": reply.map_version, "distances": _unpack(reply.distances_f32),
                "gradients": _unpack(reply.gradients_xyz_f32), "observed": _unpack(reply.observed, "B")}

    def check_spheres(self, spheres, margin_m=0.0, unknown="occupied", min_map_version=0):
        """Sphere checks (x, y, z, r) -> dict(free, clearances, observed, free_count, map_version)."""
        r = pb.CheckSpheresRequest(spheres_xyzr_f32=_floats(spheres, 4, "spheres"), margin_m=margin_m,
                                   unknown_policy=_UNKNOWN[unknown], min_map_version=min_map_version)
        reply = self._call("CheckSpheres", r)
        return {"map_version": reply.map_version, "free": _unpack(reply.free, "B"),
                "clearances": _unpack(reply.clearances_f32), "observed": _unpack(reply.observed, "B"),
                "free_count": reply.free_count}

    def info(self, min_map_version=0):
        """The daemon's MapInfo message."""
        return self._call("GetMapInfo", pb.GetMapInfoRequest(min_map_version=min_map_version))

    def mesh(self):
        """-> dict(vertices (flat xyz), normals, triangles (flat indices), map_version)."""
        chunks = self._stream("GetMesh", pb.GetMeshRequest())
        data = {"vertices": b"", "normals": b"", "triangles": b""}
        for c in chunks:
            data["vertices"] += c.vertices_xyz_f32
            data["normals"] += c.normals_xyz_f32
            data["triangles"] += c.triangles_u32
        return {"map_version": chunks[0].map_version if chunks else 0, "vertices": _unpack(data["vertices"]),
                "normals": _unpack(data["normals"]), "triangles": _unpack(data["triangles"], "I")}

    def slice(self, z_m, resolution_m=0.0, interpolation="trilinear"):
        """An ESDF slice at height z -> dict(width, height, origin, resolution, distances, observed)."""
        s = self._call("GetEsdfSlice", pb.GetEsdfSliceRequest(z_m=z_m, resolution_m=resolution_m,
                                                              interpolation=_INTERPOLATION[interpolation]))
        return {"map_version": s.map_version, "width": s.width, "height": s.height,
                "origin": (s.origin_m.x, s.origin_m.y, s.origin_m.z), "resolution": s.resolution_m,
                "distances": _unpack(s.distances_f32), "observed": _unpack(s.observed, "B")}

    # ---- map management -------------------------------------------------------------------

    def set_obstacle(self, obstacle_id, kind, pose, half_extents_m=(0, 0, 0), radius_m=0.0, half_height_m=0.0):
        """Adds or replaces a known obstacle: kind is 'box', 'sphere', 'cylinder' or 'plane'."""
        types = {"box": pb.PRIMITIVE_TYPE_BOX, "sphere": pb.PRIMITIVE_TYPE_SPHERE,
                 "cylinder": pb.PRIMITIVE_TYPE_CYLINDER, "plane": pb.PRIMITIVE_TYPE_PLANE}
        o = pb.Obstacle(id=obstacle_id, type=types[kind], radius_m=radius_m, half_height_m=half_height_m)
        o.pose.CopyFrom(_pose(pose))
        o.half_extents_m.x, o.half_extents_m.y, o.half_extents_m.z = half_extents_m
        return self._call("SetObstacles", pb.SetObstaclesRequest(obstacles=[o]))

    def remove_obstacles(self, ids):
        return self._call("RemoveObstacles", pb.RemoveObstaclesRequest(ids=list(ids)))

    def save(self, path):
        """Saves the map to path, relative to the daemon's map directory."""
        return self._call("SaveMap", pb.SaveMapRequest(path=path))

    def load(self, path):
        return self._call("LoadMap", pb.LoadMapRequest(path=path))

    def clear(self):
        return self._call("ClearMap", pb.ClearMapRequest())
