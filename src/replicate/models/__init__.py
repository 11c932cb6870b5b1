"""Energy models: the battery, the harvesters and the two sensor nodes of the paper."""
