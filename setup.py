"""Package discovery only (metadata lives in pyproject.toml).

The shipped printer profiles stay in the repository's top-level ``profiles/`` (the design names it there);
this maps that folder into the wheel as the package-data folder ``costmodel/shipped_profiles``, which is
what ``costmodel.profiles.profiles_dir`` looks for in an installed copy. pyproject.toml cannot map a
folder to a package name while also discovering packages, hence this file.
"""
from setuptools import find_packages, setup

setup(
    packages=find_packages(include=["slicerplug*", "costmodel*"]) + ["costmodel.shipped_profiles"],
    package_dir={"costmodel.shipped_profiles": "profiles"},
)
