"""Real local services for the flow tests: the fixtures ``services`` and ``on_services`` live in
tests/conftest.py (so ``mlflow_server`` can share their MLflow server); the helpers are re-exported here."""

from tests.conftest import ROOT, Services, free_port, free_ports

__all__ = ["ROOT", "Services", "free_port", "free_ports"]
