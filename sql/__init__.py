"""The SQL statements, one per file; installed as package data of ``pincode._sql`` (setup.py), read by ``pincode.core.sqlfiles``."""
