"""Test double of hello-robot-stretch4-body (2026.10): module, class and method names and signatures as the real package."""
