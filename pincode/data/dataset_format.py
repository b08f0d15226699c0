"""What makes a folder a built dataset: its manifest file and the format tag in it.

:func:`pincode.data.build.build_dataset` writes them; :func:`pincode.data.loader.open_dataset` checks
them. Both import them from here, so the loader does not import the builder.
"""

from __future__ import annotations

FORMAT = "pincode-dataset/1"
"""The ``format`` of a dataset folder's manifest (a different one is refused on opening)."""
MANIFEST = "manifest.json"
"""The file whose presence marks a finished build (``OUT/<id>/manifest.json``)."""
