"""A module of chuteflow as it was at another git revision, imported under a name of its own,
so that a benchmark can time it against the working tree's in one process (A/B)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load_module_at(rev: str, relpath: str, folder: Path, name: str):
    """``src/chuteflow/<relpath>`` at ``rev``, written into ``folder`` and imported as ``name``."""
    src = subprocess.run(["git", "show", f"{rev}:src/chuteflow/{relpath}"], cwd=ROOT,
                         check=True, capture_output=True, text=True).stdout
    path = Path(folder) / f"{name}.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod
