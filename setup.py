"""Build of motorik's compiled tick core (runtime/control/core/*.cpp -> motorik.runtime.control._core).

The package list (discovered from PACKAGE_DIRS) and the core are here; everything else is
configured in pyproject.toml. The core is C++17 with pybind11, Eigen and
Pinocchio: it calls Pinocchio's algorithms directly (through the explicit template
instantiations in the ``pin`` wheel's libpinocchio_default), so it is compiled against the
headers and libraries of the installed ``pin`` (its cmeel prefix) and Eigen from
``cmeel-eigen`` (the version Pinocchio's wheels are built with). No -march=native: the
objects must match the wheel's ABI and run on any x86-64.
"""
from __future__ import annotations

import glob
import importlib.util
import os

from pybind11.setup_helpers import ParallelCompile, Pybind11Extension, build_ext
from setuptools import setup

# import name -> folder; every folder below one of these that holds an __init__.py is a
# package (discovered, never listed by hand). `motorik` itself and `motorik.skills` (YAML
# only) are namespace packages without an __init__.py.
PACKAGE_DIRS = {
    "motorik.errors": "errors",
    "motorik.primitives": "primitives",
    "motorik.robots": "robots",
    "motorik.learners": "learners",
    "motorik.tasks": "tasks",
    "motorik.runtime": "runtime",
    "motorik.skills": "skills",
}


def discover_packages() -> list[str]:
    """Every package under PACKAGE_DIRS, as import names (sorted)."""
    packages = []
    for name, folder in PACKAGE_DIRS.items():
        packages.append(name)
        for dirpath, dirnames, files in os.walk(folder):
            dirnames[:] = sorted(d for d in dirnames if d != "__pycache__" and not d.startswith("."))
            if dirpath != folder and "__init__.py" in files:
                rel = os.path.relpath(dirpath, folder).replace(os.sep, ".")
                packages.append(f"{name}.{rel}")
    return sorted(packages)



def cmeel_prefix() -> str:
    """``<site-packages>/cmeel.prefix``, where the pin and cmeel-eigen wheels put headers and libraries."""
    spec = importlib.util.find_spec("pinocchio")
    if spec is None or spec.origin is None:
        raise RuntimeError("building motorik's core needs the 'pin' package installed (pip install pin)")
    path = os.path.dirname(spec.origin)
    while os.path.basename(path) != "cmeel.prefix":
        parent = os.path.dirname(path)
        if parent == path:
            raise RuntimeError(f"cannot find the cmeel.prefix of pinocchio ({spec.origin})")
        path = parent
    return path


PREFIX = cmeel_prefix()
LIB = os.path.join(PREFIX, "lib")
INCLUDE = os.path.join(PREFIX, "include")
if not os.path.isfile(os.path.join(INCLUDE, "eigen3", "Eigen", "Core")):
    raise RuntimeError(f"Eigen headers not found in {INCLUDE}/eigen3: pip install 'cmeel-eigen>=3.4.1,<3.5'")

core = Pybind11Extension(
    "motorik.runtime.control._core",
    sorted(glob.glob("runtime/control/core/*.cpp")),
    include_dirs=[INCLUDE, os.path.join(INCLUDE, "eigen3"), "runtime/control/core"],
    library_dirs=[LIB],
    libraries=["pinocchio_default", "boost_serialization"],
    runtime_library_dirs=[LIB],
    define_macros=[("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", None), ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
                   ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"), ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
                   ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"), ("EIGEN_MPL2_ONLY", None)],
    extra_compile_args=["-O2", "-fvisibility=hidden", "-Wno-deprecated-declarations"],
    cxx_std=17,
)

# the core's sources compile in parallel (MOTORIK_BUILD_JOBS, default: every core)
ParallelCompile("MOTORIK_BUILD_JOBS", default=0).install()
setup(packages=discover_packages(), package_dir=PACKAGE_DIRS, ext_modules=[core], cmdclass={"build_ext": build_ext})
