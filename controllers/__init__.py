"""Controllers: agents mapping an observation to an action behind one predict() protocol."""
