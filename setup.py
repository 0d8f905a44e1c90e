"""Build of the optional compiled core, ``gimbalkit._ccore`` (sources in ``csrc/``).

Everything else about the project lives in pyproject.toml. The extension is optional: on
a machine without a C compiler ``pip install`` still succeeds and gimbalkit runs on its
Python reference (``gimbalkit.backend`` prints a one-line notice).

The core must reproduce the Python reference to rounding, so floating-point contraction
(fused multiply-add) and fast-math reassociation stay off.
"""

import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

CORE = [
    "csrc/gk_quat_array.c",
    "csrc/gk_slerp_avx512.c",
    "csrc/gk_classic.c",
    "csrc/gk_madgwick.c",
    "csrc/gk_mahony.c",
    "csrc/gk_complementary.c",
    "csrc/gk_robust.c",
    "csrc/gk_covariance.c",
    "csrc/gk_mag_online.c",
]


class BuildCore(build_ext):
    """Adds numpy's headers (needed only at build time) and per-compiler flags."""

    def build_extensions(self):
        import numpy

        unix_flags = ["-O3", "-ffp-contract=off", "-fno-fast-math", "-fno-math-errno", "-fno-trapping-math"]
        for ext in self.extensions:
            ext.include_dirs.append(numpy.get_include())
            if self.compiler.compiler_type == "msvc":
                ext.extra_compile_args += ["/O2", "/fp:precise"]
            else:
                ext.extra_compile_args += unix_flags
        super().build_extensions()


setup(
    ext_modules=[
        Extension(
            "gimbalkit._ccore",
            sources=["csrc/python/ccore_module.c", *CORE],
            include_dirs=["csrc"],
            libraries=[] if sys.platform == "win32" else ["m"],
            optional=True,
        )
    ],
    cmdclass={"build_ext": BuildCore},
)
