"""Flight: the tick loop that senses, perceives, ticks the tree and sends its command, and the live status view."""
