"""Tests of the t1taichi command line."""
