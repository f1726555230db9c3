"""Control: model-based feedforward (and, later, learning control)."""
