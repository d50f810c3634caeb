"""Builds the clearance_client package with its gRPC stubs generated from ../../proto.

pip install ./clients/python (offline: pip install --no-build-isolation ./clients/python) runs
protoc with grpc_python_plugin (Debian's protobuf-compiler and protobuf-compiler-grpc, which
scripts/install-deps.sh installs) on proto/clearance/v1/*.proto; the stubs install as the
clearance.v1 package beside clearance_client. Metadata is in pyproject.toml.
"""
import os
import shutil
import subprocess

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = os.path.dirname(os.path.abspath(__file__))
PROTO_DIR = os.path.normpath(os.path.join(HERE, "..", "..", "proto"))
PROTOS = [os.path.join("clearance", "v1", name) for name in ("map_service.proto", "planning_service.proto")]


class BuildWithStubs(build_py):
    def run(self):
        super().run()
        protoc, plugin = shutil.which("protoc"), shutil.which("grpc_python_plugin")
        if protoc is None or plugin is None:
            raise SystemExit("clearance_client: generating the gRPC stubs needs protoc and grpc_python_plugin "
                             "(apt install protobuf-compiler protobuf-compiler-grpc)")
        if not all(os.path.isfile(os.path.join(PROTO_DIR, p)) for p in PROTOS):
            raise SystemExit(f"clearance_client: the API's .proto files are not in {PROTO_DIR} "
                             "(install from a clearance checkout: pip install ./clients/python)")
        out = os.path.abspath(self.build_lib)
        subprocess.check_call([protoc, f"--proto_path={PROTO_DIR}", f"--python_out={out}",
                               f"--grpc_python_out={out}", f"--plugin=protoc-gen-grpc_python={plugin}", *PROTOS],
                              cwd=PROTO_DIR)


setup(cmdclass={"build_py": BuildWithStubs})
