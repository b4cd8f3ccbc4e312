"""How a controller set does off its design point: the paper's Tables V-VII, the fault as a linear transient."""
