"""Training: the VAE and detector loops (:mod:`~lvs6d.model.train.engine`), matching, losses and
targets, and the box classifier's training.
"""
