"""How far each update order breaks the x mirror symmetry of a symmetric set-up.

    python benchmarks/experiments/mirror_symmetry.py [--steps 2000] [--scenario fig4]

The Fig. 4 wedge is symmetric about the chute's centre line; this prints, for each value of
``rules.update``, the mean of |depth - depth mirrored in x| over the mean depth after
``--steps`` steps. The synchronous update leaves only the random tie-breaks; the sequential one
(scan order x = 0 first) adds the asymmetry of its scan (docs/design-decisions.md, "The default
update order").
"""

from __future__ import annotations

import argparse

import numpy as np

from chuteflow.config import load_config
from chuteflow.model import Model
from chuteflow.resolve import resolve_config


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--scenario", default="fig4")
    a = ap.parse_args()
    for update in ("synchronous", "sequential"):
        m = Model(resolve_config(load_config(a.scenario, overrides=[f"rules.update={update}", "run.threads=1"])))
        m.step(a.steps)
        d, solid = m.state.depth(), m.state.solid
        asym = np.abs(d - d[:, ::-1]).mean() / d.mean()
        print(f"{update:>12}: solid mirror-symmetric {np.array_equal(solid, solid[:, ::-1])}, "
              f"mean |depth - mirror| / mean depth = {asym:.4f} after {a.steps} steps")


if __name__ == "__main__":
    main()
