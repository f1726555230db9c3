"""Control: model-based feedforward, its evaluation on the simulated plant, the measured closed-loop
response, and iterative learning control (designs, gate, trials)."""
