"""The co-simulation bridge: steps the plant FMU, talks to the controller nodes, records MCAP."""
