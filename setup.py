"""Which files the distribution ships; every other setting is in pyproject.toml.

The wheel holds the library ``pincode`` (its subpackages and the profiles ``pincode/profiles/*.toml``)
and two top-level folders of the repository mapped inside it, so that nothing installs under a generic
top-level name (docs/operations.md, "Installing"):

- ``schemas/`` installs as ``pincode.schemas`` (the library imports ``pincode.schemas.*``; an editable
  install resolves that name to the folder in the checkout);
- ``sql/`` installs as ``pincode._sql``, the statements as package data (``pincode.core.sqlfiles`` reads
  them through ``importlib.resources``).

``flows/`` is not in the wheel: it is the Prefect deployment's code, which runs from a checkout
(prefect.yaml's pull step; flows/caching.py hashes the checkout's source folders), and the library never
imports it. pyproject.toml cannot list packages found by ``find`` and mapped ones together, hence this file.
"""

from setuptools import find_packages, setup

MAPPED = {"pincode.schemas": "schemas", "pincode._sql": "sql"}

setup(
    packages=[*find_packages(include=["pincode", "pincode.*"]), "pincode.profiles", *MAPPED],
    package_dir=MAPPED,
    package_data={"pincode.profiles": ["*.toml"], "pincode._sql": ["*.sql"]},
)
