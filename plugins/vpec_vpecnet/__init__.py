"""VPEC-Net: the paper's pressure-estimation network (full and light), its estimator plugin
``vpecnet``, training, evaluation and bundled models."""
