"""Grid data and power flow: the case file, its network matrices, Newton-Raphson with FACTS and targets."""
