"""The pose-log lake: ingest, validation, quarantine, atomic publishing, catalog and views."""
