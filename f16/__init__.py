"""Nonlinear longitudinal F-16 model and the paper reproduction (section IV)."""
