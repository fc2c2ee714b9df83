"""Reports on a model: what a configuration builds (``lvs6d describe``), the VAE's reconstruction
report and iso-level, and the VAE behind ``lvs6d split``'s reconstruction score.
"""
