"""Data contracts: one pandera model per table, with units in the field descriptions."""
