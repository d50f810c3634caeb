#!/usr/bin/python3
"""Example: map a wall in front of a camera through clearanced, then ask distances and spheres.

  build/bin/clearanced &                      # in another terminal
  pip install ./clients/python                # once (or run it from the checkout as it is)
  python3 clients/python/examples/query_example.py [--server 127.0.0.1:50051]
"""
import argparse
import os
import sys

try:
    from clearance_client import Client  # installed: pip install ./clients/python
except ImportError:  # run from a checkout without installing
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    from clearance_client import Client


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--server", default="127.0.0.1:50051")
    parser.add_argument("--token-file")
    args = parser.parse_args()
    token = open(args.token_file).read().strip() if args.token_file else None
    with Client(args.server, token=token) as client:
        # A 64x48 camera at the origin looking along +z at a wall 2 m away (camera frame = world).
        width, height, f = 64, 48, 40.0
        depth = [2.0] * (width * height)
        identity = ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
        reply = client.integrate_depth(depth, width, height, f, f, width / 2, height / 2, identity)
        print("integrated %d points -> map version %d" % (reply.points_integrated, reply.map_version))
        q = client.query([[0.0, 0.0, 1.0], [0.0, 0.0, 1.5], [0.0, 0.0, 9.0]])
        for i, z in enumerate((1.0, 1.5, 9.0)):
            state = "%.3f m" % q["distances"][i] if q["observed"][i] else "unknown"
            print("distance at z=%.1f: %s" % (z, state))
        s = client.check_spheres([[0, 0, 1.0, 0.5], [0, 0, 1.8, 0.5]])
        print("spheres free:", list(s["free"]), "clearances:", ["%.3f" % c for c in s["clearances"]])


if __name__ == "__main__":
    main()
