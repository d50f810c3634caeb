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
        from clearance.v1 import map_service_pb2, map_service_pb2_grpc, planning_service_pb2, planning_service_pb2_grpc
        return map_service_pb2, map_service_pb2_grpc, planning_service_pb2, planning_service_pb2_grpc
    except ImportError:
        pass
    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [os.environ.get("CLEARANCE_PYTHON_STUBS", ""),
                  os.path.join(here, "..", "..", "..", "build", "python")]
    for path in candidates:
        if path and os.path.isfile(os.path.join(path, "clearance", "v1", "map_service_pb2.py")):
            sys.path.insert(0, os.path.abspath(path))
            from clearance.v1 import (map_service_pb2, map_service_pb2_grpc, planning_service_pb2,
                                      planning_service_pb2_grpc)
            return map_service_pb2, map_service_pb2_grpc, planning_service_pb2, planning_service_pb2_grpc
    raise ImportError("clearance gRPC stubs not found: build the clearance_python_stubs target "
                      "(scripts/test.sh does) or set CLEARANCE_PYTHON_STUBS to BUILD_DIR/python")


pb, pb_grpc, pl, pl_grpc = _import_stubs()
import grpc  # noqa: E402  (python3-grpcio)

__all__ = ["Client", "ClearanceError", "pb", "pl"]


class ClearanceError(RuntimeError):
    """A call failed: .code is the grpc.StatusCode, str() the daemon's message."""

    def __init__(self, method, error=None, code=None, details=None):
        self.code = error.code() if error is not None else code
        self.details = error.details() if error is not None else details
        super().__init__("%s failed: %s: %s" % (method, self.code.name, self.details))


def _pack(values, width, name, typecode, unit="values"):
    """Packs values (numpy array, flat or nested sequence) as little-endian float32 ("f") or
    float64 ("d") bytes; width > 0 requires a multiple of width values."""
    if _np is not None and isinstance(values, _np.ndarray):
        flat = _np.ascontiguousarray(values, dtype={"f": "<f4", "d": "<f8"}[typecode]).reshape(-1)
        data, count = flat.tobytes(), flat.size
    else:
        flat = array.array(typecode)
        for v in values:
            if isinstance(v, (list, tuple)) or (_np is not None and isinstance(v, _np.ndarray)):
                flat.extend(float(x) for x in v)
            else:
                flat.append(float(v))
        if sys.byteorder != "little":
            flat.byteswap()
        data, count = flat.tobytes(), len(flat)
    if width and count % width != 0:
        raise ValueError("%s: %d values is not a multiple of %d %s" % (name, count, width, unit))
    return data


def _floats(values, width, name):
    return _pack(values, width, name, "f")


def _doubles(values, width, name):
    """Joint values: float64, a multiple of the robot's joint count."""
    return _pack(values, width, name, "d", "joints")


def _unpack(data, typecode="f"):
    a = array.array(typecode)
    a.frombytes(data)
    if sys.byteorder != "little" and typecode != "B":
        a.byteswap()
    if _np is not None:
        return _np.frombuffer(data, dtype={"f": "<f4", "d": "<f8", "I": "<u4", "B": "u1"}[typecode]).copy()
    return a.tolist()


def _rows(flat, width):
    """A flat array as rows of `width` (a numpy matrix or a list of lists)."""
    if _np is not None:
        return _np.asarray(flat).reshape(-1, width)
    return [list(flat[i:i + width]) for i in range(0, len(flat), width)]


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
_CHECKER = {"esdf": pl.CHECKER_ESDF, "occupancy": pl.CHECKER_OCCUPANCY}
_MOTION = {"auto": pl.MOTION_CHECK_UNSPECIFIED, "discrete": pl.MOTION_CHECK_DISCRETE,
           "certified": pl.MOTION_CHECK_CERTIFIED}
_VERDICT = {pl.STATE_VERDICT_VALID: "valid", pl.STATE_VERDICT_OUT_OF_BOUNDS: "out_of_bounds",
            pl.STATE_VERDICT_SELF_COLLISION: "self_collision", pl.STATE_VERDICT_ENVIRONMENT: "environment",
            pl.STATE_VERDICT_UNSPECIFIED: "unspecified"}


def _check_options(checker="esdf", unknown="occupied", margin_m=None, motion="auto", motion_resolution=0.0,
                   min_map_version=0):
    # margin_m None: the daemon's default (half a voxel); 0 asks for none.
    o = pl.CheckOptions(checker=_CHECKER[checker], unknown_policy=_UNKNOWN[unknown],
                        motion_check=_MOTION[motion], motion_resolution=motion_resolution,
                        min_map_version=min_map_version)
    if margin_m is not None:
        o.margin_m = margin_m
    return o


def _trajectory(t):
    n = len(t.joint_names)
    return {"joint_names": list(t.joint_names), "waypoints": _rows(_unpack(t.positions_f64, "d"), max(n, 1)),
            "times_s": _unpack(t.times_from_start_s_f64, "d")}


class Client:
    """A connection to clearanced. Every call has a deadline of timeout_s seconds; a daemon that
    does not answer within connect_timeout_s fails the call at once (UNAVAILABLE, naming the
    address) instead of waiting out the deadline."""

    def __init__(self, address="127.0.0.1:50051", token=None, tls_ca=None, tls_server_name=None,
                 timeout_s=30.0, max_message_bytes=64 << 20, connect_timeout_s=2.0):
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
        self._planning = pl_grpc.PlanningServiceStub(self._channel)
        self._joints = {}  # robot id -> joint count, from load_robot
        self._metadata = [("authorization", "Bearer " + token)] if token else None
        self.timeout_s = timeout_s
        self.connect_timeout_s = connect_timeout_s
        self._address = address
        self._tls = tls_ca is not None
        self._connected = False

    def _connect(self, method):
        if self._connected:
            return
        try:
            grpc.channel_ready_future(self._channel).result(timeout=self.connect_timeout_s)
        except grpc.FutureTimeoutError:
            cause = ("no clearanced listening at %s (nothing answered within %g s: is the daemon running, "
                     "and is the address right?)" % (self._address, self.connect_timeout_s))
            if self._tls:
                cause += "; with TLS, also: does tls_ca hold the authority that signed the daemon's certificate?"
            raise ClearanceError(method, code=grpc.StatusCode.UNAVAILABLE, details=cause) from None
        self._connected = True

    def close(self):
        self._channel.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _call(self, name, request, stub=None, extra_s=0.0):
        self._connect(name)
        try:
            return getattr(stub or self._stub, name)(request, timeout=self.timeout_s + extra_s,
                                                     metadata=self._metadata, wait_for_ready=True)
        except grpc.RpcError as e:
            if e.code() == grpc.StatusCode.UNAVAILABLE:
                self._connected = False
            raise ClearanceError(name, e) from None

    def _stream(self, name, request):
        self._connect(name)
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

    # ---- planning (PlanningService) -------------------------------------------------------
    # States are sequences of joint values in the robot's joint order (load_robot's "joints"),
    # one per row: numpy arrays (N x J) or lists of lists; a flat list is read row after row.

    def _width(self, robot_id):
        if robot_id not in self._joints:
            raise ValueError("robot %r was not loaded by this client (call load_robot first)" % robot_id)
        return self._joints[robot_id]

    def load_robot(self, urdf=None, sphere_yaml=None, srdf=None, robot_id="", free_sphere=None):
        """Loads a robot from URDF text (with an optional cuRobo sphere YAML and SRDF text), or the
        built-in flying sphere: free_sphere=(radius_m, (x0, y0, z0), (x1, y1, z1)).
        -> dict(robot_id, joints [dict(name, type, lower, upper, max_velocity)], sphere_count,
        self_collision_pairs, warnings, unchanged: the same request was loaded before and nothing
        was reloaded)."""
        r = pl.LoadRobotRequest(robot_id=robot_id, urdf_xml=urdf or "", sphere_yaml=sphere_yaml or "",
                                srdf_xml=srdf or "")
        if free_sphere is not None:
            radius, lower, upper = free_sphere
            r.free_sphere.radius_m = radius
            r.free_sphere.lower_m.x, r.free_sphere.lower_m.y, r.free_sphere.lower_m.z = lower
            r.free_sphere.upper_m.x, r.free_sphere.upper_m.y, r.free_sphere.upper_m.z = upper
        reply = self._call("LoadRobot", r, self._planning)
        self._joints[reply.robot_id] = len(reply.joints)
        return {"robot_id": reply.robot_id, "name": reply.robot_name, "sphere_count": reply.sphere_count,
                "self_collision_pairs": reply.self_collision_pairs, "warnings": list(reply.warnings),
                "unchanged": reply.unchanged,
                "groups": [{"name": g.name, "joints": list(g.joint_names), "tip_links": list(g.tip_links)}
                           for g in reply.groups],
                "default_group": reply.default_group,
                "joints": [{"name": j.name, "type": j.type, "lower": j.lower, "upper": j.upper,
                            "max_velocity": j.max_velocity} for j in reply.joints]}

    def robot_spheres(self, robot_id, states):
        """World spheres of each state -> dict(spheres (N*S x 4 rows of x, y, z, r), links)."""
        r = pl.GetRobotSpheresRequest(robot_id=robot_id, states_f64=_doubles(states, self._width(robot_id), "states"))
        reply = self._call("GetRobotSpheres", r, self._planning)
        return {"sphere_count": reply.sphere_count, "spheres": _rows(_unpack(reply.spheres_xyzr_f32), 4),
                "links": list(reply.sphere_links)}

    def check_states(self, robot_id, states, **options):
        """-> dict(valid (bytes per state), verdicts (names), min_clearances, valid_count, map_version).
        options: checker ('esdf' | 'occupancy'), unknown, margin_m, min_map_version."""
        r = pl.CheckStatesRequest(robot_id=robot_id, states_f64=_doubles(states, self._width(robot_id), "states"),
                                  options=_check_options(**options))
        reply = self._call("CheckStates", r, self._planning)
        return {"map_version": reply.map_version, "valid": _unpack(reply.valid, "B"),
                "verdicts": [_VERDICT[v] for v in reply.verdicts], "min_clearances": _unpack(reply.min_clearances_f32),
                "valid_count": reply.valid_count}

    def check_motions(self, robot_id, from_states, to_states, **options):
        """-> dict(valid, last_valid_fraction, valid_count, states_checked, map_version).
        options as check_states, plus motion ('auto' | 'discrete' | 'certified'), motion_resolution."""
        w = self._width(robot_id)
        r = pl.CheckMotionsRequest(robot_id=robot_id, from_states_f64=_doubles(from_states, w, "from_states"),
                                   to_states_f64=_doubles(to_states, w, "to_states"), options=_check_options(**options))
        reply = self._call("CheckMotions", r, self._planning)
        return {"map_version": reply.map_version, "valid": _unpack(reply.valid, "B"),
                "last_valid_fraction": _unpack(reply.last_valid_fraction_f64, "d"), "valid_count": reply.valid_count,
                "states_checked": reply.states_checked}

    def check_trajectory(self, robot_id, waypoints, **options):
        """-> dict(valid, first_invalid_index (-1 when valid), first_invalid_verdict, min_clearance_m)."""
        r = pl.CheckTrajectoryRequest(robot_id=robot_id,
                                      waypoints_f64=_doubles(waypoints, self._width(robot_id), "waypoints"),
                                      options=_check_options(**options))
        reply = self._call("CheckTrajectory", r, self._planning)
        return {"map_version": reply.map_version, "valid": reply.valid,
                "first_invalid_index": reply.first_invalid_index,
                "first_invalid_verdict": _VERDICT[reply.first_invalid_verdict], "min_clearance_m": reply.min_clearance_m}

    def plan(self, robot_id, start, goal, planner="RRTConnect", time_s=1.0, velocity_scale=1.0, simplify=True,
             escape_endpoints=True, escape_max_depth_m=None, planner_range=0.0, preferred_margin_m=0.0,
             preferred_fraction=0.0, group="", seed=0, **options):
        """Plans start -> goal (joint values in order) with planner RRTConnect, RRTConnectOMPL, RRTstar, PRM,
        LazyPRM, BITstar, KPIECE1, chomp or <planner>+chomp; planner_range: the OMPL planner's longest edge (0: the edge along
        which no sphere of the robot moves more than 0.5 m).
        escape_endpoints: a start or goal the map alone refuses (within the margin, or up to escape_max_depth_m
        (default 0.02) inside an obstacle) is left along a path on which no sphere comes closer to an obstacle
        (the default; False: refused as START/GOAL_IN_COLLISION).
        preferred_margin_m: the search asks that much clearance (above the margin) for preferred_fraction
        (0: 0.5) of the budget, then the margin.
        group: the SRDF group to plan ("": the robot's default_group, or every joint); start is the whole
        robot, goal the whole robot or the group's joints; the trajectory holds the group's joints.
        seed: non-zero, the same request on the same map version gives the same path (not with PRM, BITstar
        or KPIECE1: INVALID_ARGUMENT); 0, a different search every call.
        -> dict(error_code (MoveIt's name), message, joint_names, waypoints (rows), times_s, planning_time_s,
        stages {name: ms}, path_length, min_clearance_m, margin_m (the one the path clears), state_checks,
        optimize (dict or None), map_version, start_escape_waypoints, goal_escape_waypoints,
        detoured_segments). options as check_states."""
        r = pl.MotionPlanRequest(robot_id=robot_id, planner_id=planner, allowed_planning_time_s=time_s,
                                 max_velocity_scaling_factor=velocity_scale, skip_simplification=not simplify,
                                 escape_endpoints=escape_endpoints, planner_range=planner_range,
                                 preferred_margin_m=preferred_margin_m, preferred_fraction=preferred_fraction,
                                 group_name=group, seed=int(seed), options=_check_options(**options))
        if escape_max_depth_m is not None:
            r.escape_max_depth_m = float(escape_max_depth_m)
        r.start_state.position.extend(float(v) for v in start)
        r.goal_state.position.extend(float(v) for v in goal)
        reply = self._call("Plan", r, self._planning, extra_s=time_s)
        out = {"error_code": reply.error_code_name, "message": reply.message, "planner": reply.planner_id,
               "planning_time_s": reply.planning_time_s, "stages": {s.stage: s.ms for s in reply.stages},
               "path_length": reply.path_length, "min_clearance_m": reply.min_clearance_m,
               "state_checks": reply.state_checks, "map_version": reply.map_version, "optimize": None,
               "start_escape_waypoints": reply.start_escape_waypoints,
               "goal_escape_waypoints": reply.goal_escape_waypoints,
               "detoured_segments": reply.detoured_segments, "margin_m": reply.margin_m}
        out.update(_trajectory(reply.trajectory))
        if reply.HasField("optimize"):
            o = reply.optimize
            out["optimize"] = {"iterations": o.iterations, "cost_before": o.cost_before, "cost_after": o.cost_after,
                               "used": o.used}
        return out

    def optimize(self, robot_id, seed, waypoints=0, algorithm="", time_s=1.0, **options):
        """CHOMP-style optimisation of a seed (two states: a straight line; or a path) on the ESDF.
        -> dict(valid, joint_names, waypoints, times_s, iterations, cost_before, cost_after, min_clearance_m)."""
        r = pl.OptimizeRequest(robot_id=robot_id, seed_f64=_doubles(seed, self._width(robot_id), "seed"),
                               options=_check_options(**options))
        r.optimizer.waypoints = waypoints
        r.optimizer.algorithm = algorithm
        r.optimizer.time_limit_s = time_s
        reply = self._call("Optimize", r, self._planning, extra_s=time_s)
        out = {"valid": reply.valid, "iterations": reply.stats.iterations, "cost_before": reply.stats.cost_before,
               "cost_after": reply.stats.cost_after, "min_clearance_m": reply.min_clearance_m,
               "optimize_ms": reply.optimize_ms, "map_version": reply.map_version}
        out.update(_trajectory(reply.trajectory))
        return out
