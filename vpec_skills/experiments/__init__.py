"""Experiments that exercise the whole stack: the paper's reproduced experiments and the
fault-injection campaign (:mod:`vpec_skills.experiments.faults`)."""
