"""Build the C++ geometry module with CMake when pip builds fluidsurf.

Everything else lives in pyproject.toml. The extension is configured from the top-level
CMakeLists.txt with the tests off; CMake writes the module where setuptools expects it
(the source package for an editable install, the build tree otherwise).
"""

import os
import pathlib
import subprocess
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = pathlib.Path(__file__).resolve().parent


class CMakeExtension(Extension):
    def __init__(self, name: str):
        super().__init__(name, sources=[])


class CMakeBuild(build_ext):
    def build_extension(self, ext: Extension) -> None:
        target = pathlib.Path(self.get_ext_fullpath(ext.name)).resolve()
        build_dir = ROOT / "build" / "pip"
        build_dir.mkdir(parents=True, exist_ok=True)
        configure = [
            "cmake", "-S", str(ROOT), "-B", str(build_dir),
            "-DCMAKE_BUILD_TYPE=Release",
            "-DFLUIDSURF_BUILD_TESTS=OFF",
            f"-DFLUIDSURF_MODULE_OUTPUT_DIR={target.parent}",
            f"-DPython_EXECUTABLE={sys.executable}",
            f"-DPYTHON_EXECUTABLE={sys.executable}",
        ]
        subprocess.run(configure, check=True)
        jobs = str(os.cpu_count() or 1)
        subprocess.run(["cmake", "--build", str(build_dir), "--target", "_geometry",
                        "-j", jobs], check=True)


setup(ext_modules=[CMakeExtension("fluidsurf._geometry")], cmdclass={"build_ext": CMakeBuild})
