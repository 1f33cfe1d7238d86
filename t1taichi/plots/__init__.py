"""Publication figures drawn with matplotlib (Agg, never a window)."""
