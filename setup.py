"""Build of viip's compiled extensions: the tick core, ``viip.core._core``
(src/viip/core/_core.cpp), the base estimator, ``viip.estimation._estimator``
(src/viip/estimation/_estimator.cpp), and the closed-loop harness, ``viip.sim._harness``
(src/viip/sim/_harness.cpp).

Everything else is in pyproject.toml. The core uses pinocchio's C++ algorithms
header-only; the headers come with the ``pin`` wheel (under ``cmeel.prefix``), Eigen's
with ``cmeel-eigen``, both build requirements. The harness uses MuJoCo's C API: its
headers and ``libmujoco`` come with the ``mujoco`` wheel (a build requirement too). Each
extension is optional: where it does not compile, viip installs and runs that part on its
Python path (``viip.core.AVAILABLE`` and ``viip.sim.harness.COMPILED`` tell, ``viip bench``
prints both).
"""

import os
import sys

from pybind11.setup_helpers import Pybind11Extension
from setuptools import setup


def _cmeel_include() -> list[str]:
    """The include folders of the build environment's cmeel prefix (pinocchio, boost, Eigen)."""
    for entry in sys.path:
        inc = os.path.join(entry, "cmeel.prefix", "include")
        if os.path.isdir(os.path.join(inc, "pinocchio")):
            return [inc, os.path.join(inc, "eigen3")]
    return []


def _mujoco_dir() -> str | None:
    """The build environment's ``mujoco`` package folder (headers and libmujoco), found
    without importing it."""
    for entry in sys.path:
        pkg = os.path.join(entry, "mujoco")
        if os.path.isfile(os.path.join(pkg, "include", "mujoco", "mujoco.h")):
            return pkg
    return None


# pinocchio's joint variant needs these (its CMake targets set them)
_DEFINES = [("BOOST_MPL_LIMIT_LIST_SIZE", "30"), ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
            ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None), ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
            ("NDEBUG", None)]
# built where it runs (pip builds it from source), so tuned for this CPU: -march=native
# halves the resolver's time on Talos (docs/benchmarks.md); VIIP_PORTABLE=1 leaves it out
_FLAGS = ["-O3"] + ([] if os.environ.get("VIIP_PORTABLE", "") not in ("", "0") else ["-march=native"])

core = Pybind11Extension(
    "viip.core._core",
    ["src/viip/core/_core.cpp"],
    depends=["src/viip/core/buffers.hpp", "src/viip/core/contact.hpp", "src/viip/core/fastcall.hpp",
             "src/viip/core/joints.hpp",
             "src/viip/core/solver.hpp"],
    include_dirs=_cmeel_include(),
    cxx_std=17,
    define_macros=_DEFINES,
    extra_compile_args=_FLAGS,
)
core.optional = True  # no compiler, no headers: install anyway, on the Python path

# the base estimator's twin (viip.estimation.compiled); optional the same way
estimator = Pybind11Extension(
    "viip.estimation._estimator",
    ["src/viip/estimation/_estimator.cpp"],
    depends=["src/viip/core/fastcall.hpp", "src/viip/core/joints.hpp"],
    include_dirs=_cmeel_include(),
    cxx_std=17,
    define_macros=_DEFINES,
    extra_compile_args=_FLAGS,
)
estimator.optional = True


def _numpy_random() -> tuple[str, str] | None:
    """The build environment's numpy include folder and the folder of its ``libnpyrandom``
    (numpy's distributions, which the harness's sensor noise is drawn with), found without
    importing numpy."""
    for entry in sys.path:
        pkg = os.path.join(entry, "numpy")
        inc = os.path.join(pkg, "_core", "include")
        lib = os.path.join(pkg, "random", "lib")
        if os.path.isfile(os.path.join(inc, "numpy", "random", "distributions.h")) and \
                os.path.isfile(os.path.join(lib, "libnpyrandom.a")):
            return inc, lib
    return None


extensions = [core, estimator]
_mj = _mujoco_dir()
_libmujoco = sorted(f for f in os.listdir(_mj) if f.startswith("libmujoco.so")) if _mj else []
_np_random = _numpy_random()
if _libmujoco and _np_random:
    harness = Pybind11Extension(
        "viip.sim._harness",
        ["src/viip/sim/_harness.cpp"],
        depends=["src/viip/core/buffers.hpp", "src/viip/core/fastcall.hpp"],
        include_dirs=[os.path.join(_mj, "include"), _np_random[0]],
        library_dirs=[_np_random[1]],
        libraries=["npyrandom"],
        cxx_std=17,
        # linked against the wheel's libmujoco by its soname: `import mujoco` has loaded it
        # when viip.sim.harness imports this module
        extra_link_args=[os.path.join(_mj, _libmujoco[-1])],
        # the reference's arithmetic, operation by operation: no fused multiply-add
        extra_compile_args=["-O2", "-ffp-contract=off"],
    )
    harness.optional = True
    extensions.append(harness)

# the extensions compiled at once, one a core (each is one translation unit; pinocchio's
# templates make the core and the estimator a minute and more each)
setup(ext_modules=extensions, options={"build_ext": {"parallel": max(1, min(len(extensions), os.cpu_count() or 1))}})
