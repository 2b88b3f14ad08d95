"""Pins BLAS to one thread before any module of this service imports numpy (placectl.transport.blas)."""

from placectl.transport.blas import limit_blas_threads

limit_blas_threads()
