"""Independent reference formulations used by the tests (no production Jacobian or velocity code)."""
