"""The bundled UniPR model in plain PyTorch (the ``model`` extra): shape VAE, stereo triplane
detector, training and prediction (``docs/model.md``).

Importing this package imports nothing heavy; torch is imported by the modules that need it.
"""
