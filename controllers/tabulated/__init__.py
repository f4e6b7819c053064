"""The paper's tabulated one-step prediction-map controller: the blocks of its Figure 3."""

from __future__ import annotations

from pathlib import Path

from quad_env.jit import drop_stale_cache

drop_stale_cache(Path(__file__).parent)
