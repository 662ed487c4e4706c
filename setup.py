"""Build hook for the one thing pyproject.toml cannot declare stably: the optional C extension.

The HID decoder's hot path is compiled when a C compiler is at hand. Without one, fwd installs
and decodes the same in pure Python (drivers/hid/decoder.py is the reference the extension is
tested against).
"""

from setuptools import Extension, setup

setup(ext_modules=[Extension("fwd.drivers.hid._framereader", ["drivers/hid/_framereader.c"], optional=True)])
