"""Test double of hello-robot-stretch4-body (2026.10).

Module, class and method names and signatures as the real package.
"""
