"""The bundled UniPR model in plain PyTorch (the ``model`` extra): shape VAE, stereo triplane
detector, training and prediction (``docs/model.md``).

One subpackage per role, each importing only the roles before it (and ``config`` / ``presets``
at this level), so that no two modules import each other (``tests/test_architecture.py``):

- :mod:`~lvs6d.model.nets`: the torch modules (backbones, triplane, decoder, heads, VAE, UniPR,
  the box classifier's module);
- :mod:`~lvs6d.model.io`: checkpoints and the bundled weights;
- :mod:`~lvs6d.model.infer`: prediction, its post-processing pipeline and its output files;
- :mod:`~lvs6d.model.train`: training loops, matching, losses, targets, the classifier's training;
- :mod:`~lvs6d.model.report`: ``lvs6d describe``'s summary, the VAE reports, the split VAE.

Importing this package imports nothing heavy; torch is imported by the modules that need it.
"""
