"""The compiled small cascade's build (:mod:`hqp.methods.compiled_cascade`); all else is in pyproject.toml.

Here and not in pyproject.toml's static table because the extension reads arrays through numpy's
C API, whose headers only numpy can say where they are (``numpy.get_include()``). Built against
numpy 2's headers for the numpy 1.23 API (numpy's default target), so the one build loads under
every numpy the package takes (``numpy>=1.24``). Optional: an install without a C compiler
succeeds, and the Python small cascade answers (``hqp.methods.compiled_cascade.STATUS`` says why).
DAQP's C sources are those of its 0.11.0 release (hqp/_native/daqp, MIT), built with the flags of
DAQP's own Python wheel.
"""

from pathlib import Path

import numpy
from setuptools import Extension, setup

DAQP = Path("hqp/_native/daqp")

setup(
    ext_modules=[
        Extension(
            "hqp.methods._small_cascade",
            sources=["hqp/_native/small_cascade.c", *sorted(p.as_posix() for p in (DAQP / "src").glob("*.c"))],
            include_dirs=[(DAQP / "include").as_posix(), numpy.get_include()],
            depends=[p.as_posix() for p in sorted((DAQP / "include").glob("*.h"))],
            define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_23_API_VERSION")],
            extra_compile_args=["-O3", "-DPROFILING", "-fassociative-math", "-fno-signed-zeros", "-fno-trapping-math"],
            optional=True,
        )
    ]
)
