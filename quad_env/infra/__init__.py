"""What every part shares: input checks, the cache, owned output folders, numba, moved modules."""
