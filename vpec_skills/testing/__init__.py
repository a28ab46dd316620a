"""Tools for plugin authors: the conformance contracts (:mod:`vpec_skills.testing.contracts`)
and the runner behind ``vpec check-plugin`` (:mod:`vpec_skills.testing.runner`).

Both need pytest (``pip install 'vpec-skills[testing]'``).
"""
