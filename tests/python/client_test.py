#!/usr/bin/python3
"""The Python client end to end against a live clearanced (started here on an ephemeral port).

usage: client_test.py CLEARANCED STUBS_DIR
"""
import os
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "clients", "python"))
DAEMON, STUBS = sys.argv[1], sys.argv[2]
os.environ["CLEARANCE_PYTHON_STUBS"] = STUBS
del sys.argv[1:3]

from clearance_client import Client, ClearanceError  # noqa: E402
import grpc  # noqa: E402
from live_daemon import LiveDaemon as Daemon  # noqa: E402  (beside this file)

# A 64x48 camera at the origin looking along +z at a wall 2 m away.
W, H, F = 64, 48, 40.0
IDENTITY = ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
WALL = [2.0] * (W * H)


class LiveDaemon(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="clearance-python-")
        cls.daemon = Daemon(DAEMON, cls.dir)
        cls.address = cls.daemon.address
        cls.client = Client(cls.address, timeout_s=30)
        reply = cls.client.integrate_depth(WALL, W, H, F, F, W / 2, H / 2, IDENTITY)
        cls.version = reply.map_version

    @classmethod
    def tearDownClass(cls):
        cls.client.close()
        cls.daemon.stop()

    def test_distances_in_front_of_the_wall(self):
        q = self.client.query([[0.0, 0.0, 1.0], [0.0, 0.0, 1.5], [0.0, 0.0, 9.0]])
        self.assertGreaterEqual(q["map_version"], self.version)
        self.assertEqual(list(q["observed"]), [1, 1, 0])
        # The wall is the plane z = 2 (within a voxel: sites are at interpolated crossings), and
        # the unobserved space beside the frustum counts as surface too (the default's frontier
        # sites): its side planes y = ±0.6 z lie 0.6 z / sqrt(1.36) = 0.514 z from the axis.
        self.assertAlmostEqual(q["distances"][0], min(1.0, 0.514), delta=0.05)
        self.assertAlmostEqual(q["distances"][1], min(0.5, 0.772), delta=0.05)
        self.assertLess(q["gradients"][5], -0.9)  # at z = 1.5, nearest the wall: distance falls toward +z
        self.assertEqual(len(q["gradients"]), 9)

    def test_sphere_checks(self):
        s = self.client.check_spheres([[0, 0, 1.0, 0.4], [0, 0, 1.8, 0.5], [0, 0, 9.0, 0.1]])
        self.assertEqual(list(s["free"]), [1, 0, 0])  # the last is in unknown space: occupied
        self.assertEqual(s["free_count"], 1)
        s = self.client.check_spheres([[0, 0, 9.0, 0.1]], unknown="free")
        self.assertEqual(list(s["free"]), [1])

    def test_mesh_slice_and_info(self):
        m = self.client.mesh()
        self.assertGreater(len(m["triangles"]), 0)
        self.assertEqual(len(m["triangles"]) % 3, 0)
        zs = m["vertices"][2::3]
        self.assertTrue(all(abs(z - 2.0) < 0.05 for z in zs), "wall vertices lie on z = 2")
        sl = self.client.slice(0.0)
        self.assertEqual(len(sl["distances"]), sl["width"] * sl["height"])
        info = self.client.info()
        self.assertAlmostEqual(info.voxel_size_m, 0.05, places=6)
        self.assertGreater(info.tsdf.blocks, 0)

    def test_points_obstacles_save_and_load(self):
        points = [[x * 0.05, y * 0.05, 2.0] for x in range(-10, 10) for y in range(-10, 10)]
        r = self.client.integrate_points(points, IDENTITY)
        self.assertEqual(r.points_integrated, len(points))
        self.client.set_obstacle("ball", "sphere", ((0.0, 0.0, 1.0), (1, 0, 0, 0)), radius_m=0.2)
        self.assertLess(self.client.query([[0.0, 0.0, 1.0]])["distances"][0], -0.19)
        self.client.remove_obstacles(["ball"])
        before = self.client.query([[0.0, 0.1, 1.2], [0.3, 0.0, 1.7]])
        self.client.save("py/map.db")
        self.client.clear()
        self.assertEqual(self.client.info().tsdf.blocks, 0)
        self.client.load("py/map.db")
        after = self.client.query([[0.0, 0.1, 1.2], [0.3, 0.0, 1.7]])
        self.assertEqual(list(after["distances"]), list(before["distances"]))

    def test_bad_input_names_the_field(self):
        with self.assertRaises(ClearanceError) as e:
            self.client.integrate_depth(WALL[:-1], W, H, F, F, W / 2, H / 2, IDENTITY)
        self.assertEqual(e.exception.code, grpc.StatusCode.INVALID_ARGUMENT)
        self.assertIn("depth.data", str(e.exception))
        with self.assertRaises(ClearanceError) as e:
            self.client.integrate_depth(WALL, W, H, F, F, W / 2, H / 2, ((0, 0, 0), (2.0, 0, 0, 0)))
        self.assertIn("unit quaternion", str(e.exception))
        with self.assertRaises(ClearanceError) as e:
            self.client.save("../outside.db")
        self.assertIn("..", str(e.exception))
        with self.assertRaises(ValueError):
            self.client.query([0.0, 1.0])  # not triples

    def test_planning_a_flying_sphere(self):
        robot = self.client.load_robot(free_sphere=(0.1, (-1, -1, 0.3), (1, 1, 2.2)), robot_id="py_drone")
        self.assertEqual(robot["robot_id"], "py_drone")
        self.assertEqual([j["name"] for j in robot["joints"]], ["x", "y", "z"])
        self.assertEqual(robot["sphere_count"], 1)
        # Free in front of the wall, in collision against it, outside the bounds.
        checks = self.client.check_states("py_drone", [[0, 0, 1.0], [0, 0, 1.95], [0, 0, 2.5]])
        self.assertEqual(checks["verdicts"], ["valid", "environment", "out_of_bounds"])
        self.assertAlmostEqual(checks["min_clearances"][0], min(1.0, 0.514) - 0.1, delta=0.06)  # the frustum's side
        # A known plate across the straight line: the plan goes around it.
        self.client.set_obstacle("plate", "box", ((0, 0, 1.15), (1, 0, 0, 0)), half_extents_m=(0.3, 0.3, 0.05))
        try:
            r = self.client.plan("py_drone", [0, 0, 0.8], [0, 0, 1.5], planner="RRTConnect+chomp", time_s=5.0,
                                 unknown="free")
            self.assertEqual(r["error_code"], "SUCCESS", r["message"])
            self.assertEqual(r["joint_names"], ["x", "y", "z"])
            rows = [list(map(float, w)) for w in r["waypoints"]]
            self.assertEqual(rows[0], [0, 0, 0.8])
            self.assertEqual(rows[-1], [0, 0, 1.5])
            self.assertEqual(len(r["times_s"]), len(rows))
            self.assertIn("plan", r["stages"])
            self.assertIsNotNone(r["optimize"])
            # Every waypoint clears the plate (|x|, |y| <= 0.3, |z - 1.15| <= 0.05) by the radius.
            for x, y, z in rows:
                dx, dy, dz = max(abs(x) - 0.3, 0), max(abs(y) - 0.3, 0), max(abs(z - 1.15) - 0.05, 0)
                self.assertGreater((dx * dx + dy * dy + dz * dz) ** 0.5, 0.1 - 1e-6)
            # With a 5 cm preferred margin, where the plate leaves room, every waypoint clears it by 5 cm.
            p = self.client.plan("py_drone", [0, 0, 0.8], [0, 0, 1.5], planner="RRTConnect+chomp", time_s=2.0,
                                 unknown="free", preferred_margin_m=0.05)
            self.assertEqual(p["error_code"], "SUCCESS", p["message"])
            self.assertAlmostEqual(p["margin_m"], 0.05, places=6)
            self.assertGreater(p["min_clearance_m"], 0.05 - 0.002)
            t = self.client.check_trajectory("py_drone", rows, unknown="free")
            self.assertTrue(t["valid"])
            self.assertEqual(t["first_invalid_index"], -1)
            m = self.client.check_motions("py_drone", [[0, 0, 0.8]], [[0, 0, 1.5]], unknown="free")
            self.assertEqual(list(m["valid"]), [0])  # straight through the plate
            # A goal 1 cm into the plate's underside: refused when escapes are off, escaped by default.
            touching = [0, 0, 1.01]
            r = self.client.plan("py_drone", [0, 0, 0.8], touching, time_s=5.0, unknown="free", escape_endpoints=False)
            self.assertEqual(r["error_code"], "GOAL_IN_COLLISION")
            r = self.client.plan("py_drone", [0, 0, 0.8], touching, time_s=5.0, unknown="free", planner_range=0.5)
            self.assertEqual(r["error_code"], "SUCCESS", r["message"])
            self.assertEqual(list(map(float, r["waypoints"][-1])), touching)
            self.assertGreaterEqual(r["goal_escape_waypoints"], 1)
            self.assertEqual(r["start_escape_waypoints"], 0)
            self.assertEqual(r["detoured_segments"], 0)  # under "unknown is free" certified implies discrete
            r = self.client.plan("py_drone", [0, 0, 0.8], touching, unknown="free", escape_endpoints=True,
                                 escape_max_depth_m=0.005)
            self.assertEqual(r["error_code"], "GOAL_IN_COLLISION")
            self.assertIn("inside an obstacle", r["message"])
            with self.assertRaises(ClearanceError) as e:
                self.client.plan("py_drone", [0, 0, float("nan")], [0, 0, 1.5])
            self.assertEqual(e.exception.code, grpc.StatusCode.INVALID_ARGUMENT)
            self.assertIn("start_state.position[2]", str(e.exception))
            with self.assertRaises(ClearanceError) as e:
                self.client.plan("py_drone", [0, 0, 0.8], [0, 0, 1.5], planner="chomp", checker="occupancy")
            self.assertEqual(e.exception.code, grpc.StatusCode.FAILED_PRECONDITION)  # no OctoMap in this daemon
        finally:
            self.client.remove_obstacles(["plate"])

    def test_example_script_runs(self):
        out = subprocess.run([sys.executable, os.path.join(HERE, "..", "..", "clients", "python", "examples",
                                                           "query_example.py"), "--server", self.address],
                             capture_output=True, text=True, timeout=60,
                             env=dict(os.environ, CLEARANCE_PYTHON_STUBS=STUBS))
        self.assertEqual(out.returncode, 0, out.stderr)
        self.assertIn("spheres free", out.stdout)


if __name__ == "__main__":
    unittest.main(verbosity=2)
