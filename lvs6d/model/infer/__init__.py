"""Prediction with a trained checkpoint: the network forward on a stereo pair, then the ordered
post-processing pipeline (:mod:`lvs6d.model.infer.postprocess`: duplicate suppression, meshes,
box correction, stereo refinement, naming, support-plane box fit), and the files it writes.
"""
