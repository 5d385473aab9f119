"""Build of viip's compiled tick core, ``viip.core._core`` (src/viip/core/_core.cpp), and of
the compiled base estimator, ``viip.estimation._estimator`` (src/viip/estimation/_estimator.cpp).

Everything else is in pyproject.toml. The core uses pinocchio's C++ algorithms
header-only; the headers come with the ``pin`` wheel (under ``cmeel.prefix``), Eigen's
with ``cmeel-eigen``, both build requirements. The extension is optional: where it does
not compile, viip installs and runs on its Python path (``viip.core.AVAILABLE`` tells,
``viip bench`` prints it).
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
    include_dirs=_cmeel_include(),
    cxx_std=17,
    define_macros=_DEFINES,
    extra_compile_args=_FLAGS,
)
estimator.optional = True

setup(ext_modules=[core, estimator])
