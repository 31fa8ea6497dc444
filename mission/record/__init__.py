"""Record: the flight folder, written crash-safely while flying and read back for the inspection."""
