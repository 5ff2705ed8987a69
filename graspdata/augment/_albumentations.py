"""Importing albumentations 2.0.8 the quiet way.

Measured: a plain ``import albumentations`` (1) sends an HTTPS request to pypi.org to look for
updates, synchronously, timeout 2 s, unless ``NO_ALBUMENTATIONS_UPDATE`` is set; and (2) imports
torch whenever torch is installed (``albumentations.pytorch``: +1.1 s of the 1.6 s import here).
graspdata makes no network calls and keeps torch out of everything but ``train``, so the first
import sets the variable (unless the user did) and, only when torch is not loaded yet, skips
``albumentations.pytorch``. ``import albumentations.pytorch`` still works afterwards; only its
names are missing from the top-level ``albumentations`` namespace (e.g. ``A.ToTensorV2``).
"""

from __future__ import annotations

import os
import sys


def load():
    """The albumentations module, imported as described above."""
    if "albumentations" in sys.modules:
        return sys.modules["albumentations"]
    os.environ.setdefault("NO_ALBUMENTATIONS_UPDATE", "1")
    block = "torch" not in sys.modules and "albumentations.pytorch" not in sys.modules
    if block:
        sys.modules["albumentations.pytorch"] = None  # makes its optional import fail quietly
    try:
        import albumentations
    finally:
        if block and sys.modules.get("albumentations.pytorch", 0) is None:
            del sys.modules["albumentations.pytorch"]
    return albumentations


load()
