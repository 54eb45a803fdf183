"""cosim: co-simulation engine for connectivity-aware lateral control."""
