"""Every package exposes its public names the same way (``pincode.core.lazy``): each name resolves, none is
shadowed by a submodule of the same name, and importing the packages loads no heavy library."""

import importlib
import pkgutil
import subprocess
import sys

import pytest

PACKAGES = (
    "core",
    "sim",
    "lake",
    "data",
    "model",
    "baselines",
    "registry",
    "train",
    "eval",
    "forecast",
    "report",
    "retrain",
    "bench",
)


@pytest.mark.parametrize("name", PACKAGES)
def test_every_public_name_resolves_and_no_submodule_shadows_it(name):
    package = importlib.import_module(f"pincode.{name}")
    assert package.__all__ == sorted(package._EXPORTS) and dir(package) == package.__all__
    submodules = {m.name for m in pkgutil.iter_modules(package.__path__)}
    assert not set(package.__all__) & submodules, "a public name that is also a submodule is shadowed once imported"
    for public in package.__all__:
        value = getattr(package, public)
        assert getattr(importlib.import_module(package._EXPORTS[public]), public) is value
    with pytest.raises(AttributeError, match=f"pincode.{name}.*no_such_name"):
        _ = package.no_such_name


def test_importing_every_package_does_no_heavy_work():
    code = (
        "import sys\n"
        + "".join(f"import pincode.{p}\n" for p in PACKAGES)
        + "print(sorted(m for m in ('torch', 'duckdb', 'mlflow', 'pandas', 'pyarrow', 'prefect') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]"
