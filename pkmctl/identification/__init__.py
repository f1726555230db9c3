"""Identification: parameter-linear dynamics, base parameters, derivative estimation, least squares."""
