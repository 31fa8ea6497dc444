"""State: what the flight knows between ticks, each piece with one owner (pose, cage, rope map, drain, flight facts)."""
