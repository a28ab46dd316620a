"""The ``vpec`` command line; subcommands are entry points in ``vpec_skills.commands``."""
