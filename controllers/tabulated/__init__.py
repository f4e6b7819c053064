"""The paper's tabulated one-step prediction-map controller: the blocks of its Figure 3."""

from __future__ import annotations

from pathlib import Path

from quad_env.infra.jit import drop_stale_cache

here = Path(__file__).parent
drop_stale_cache(here, here.parent / "estimation")  # its search calls the lag observer
