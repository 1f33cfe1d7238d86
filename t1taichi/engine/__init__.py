"""The Taichi side: runtime, device state, kernels, step engines."""
