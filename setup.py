"""Build hook for the one thing pyproject.toml cannot declare stably: the optional C extension.

Two hot paths are compiled when a C compiler is at hand: the HID decoder's and a TUIO source's
steady cursor frames. Without one, fwd installs and decodes the same in pure Python (the Python
paths are the references the extensions are tested against).
"""

from setuptools import Extension, setup

setup(ext_modules=[
    Extension("fwd.drivers.hid._framereader", ["drivers/hid/_framereader.c"], depends=["drivers/_slotspec.h"],
              optional=True),
    Extension("fwd.drivers.tuio._steadyframe", ["drivers/tuio/_steadyframe.c"], depends=["drivers/_slotspec.h"],
              optional=True),
])
