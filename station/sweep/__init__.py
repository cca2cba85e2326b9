"""Acquisition (paper Sec. 3): sweep plans, running a plan against the driver processes with
live stripe triangulation, one scan from sweep to bundle, and rebuilding a cloud offline."""
