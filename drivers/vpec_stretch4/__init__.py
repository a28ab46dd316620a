"""The ``stretch4`` driver: Hello Robot's Stretch 4 through its RobotClient, in SI units."""
