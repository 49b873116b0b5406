"""Only what pyproject.toml cannot say: the C core's binding, built by cffi at install time."""

from setuptools import setup

setup(cffi_modules=["fixedpoint/_build.py:ffibuilder"])
