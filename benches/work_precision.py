#!/usr/bin/env python3
"""Work-precision benchmark: run time against error for every thermodem stepper and the numba
RK4 and scipy DOP853 peers, on the paper's example and a 3-sphere chain.

    python benches/work_precision.py [--out DIR] [--quick] [--peers DIR]

The same as `thermodem bench work-precision --peers benches/peers` (`python/thermodem/bench.py`,
which documents what is measured), with the peers taken from this repository's `benches/peers`
and the outputs written by default into `docs/img` (`work_precision_paper.png`,
`work_precision_chain.png`, `work_precision.csv`, `work_precision.json`). Needs the installed
package (`make install`, or `pip install .`) and, for the peers and the plots,
`pip install '.[bench]'`.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

if __name__ == "__main__":
    from thermodem.bench import main

    sys.exit(main(default_out=str(ROOT / "docs" / "img"),
                  default_peers=str(ROOT / "benches" / "peers")))
